import numpy as np
import pytest

from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_terms
from flexbase.robots.model import paper_3r, planar_4r_xy


@pytest.fixture(params=["paper-3r", "planar-4r-xy"])
def planar_robot(request):
    return {"paper-3r": paper_3r, "planar-4r-xy": planar_4r_xy}[request.param]()


def random_states(robot, count, seed):
    """Random states x = [xi, q, vb, dq]: deflections of centimetres, any angles, moderate speeds."""
    rng = np.random.default_rng(seed)
    k, n = robot.k, robot.n
    return [np.concatenate([rng.uniform(-0.05, 0.05, k), rng.uniform(-np.pi, np.pi, n),
                            rng.uniform(-0.5, 0.5, k), rng.uniform(-2, 2, n)]) for _ in range(count)]


def blocks(robot, x):
    """The arguments of a controller's resolve at state ``x``, from Pinocchio: (J, H_bm, H_m, vb, dq)."""
    M, nle, Jt, *_ = pinocchio_terms(x, build_pinocchio(robot))
    k = robot.k
    return (np.ascontiguousarray(Jt[:, k:]), np.ascontiguousarray(M[:k, k:]), np.ascontiguousarray(M[k:, k:]),
            x[robot.nv:robot.nv + k], x[robot.nv + k:])
