"""The controllers, by the names of SPEC section 4.  See :mod:`flexbase.controllers.base`."""

from types import ModuleType

from ..errors import FlexbaseError
from . import (
    extended_jacobian,
    pinv,
    pinv_bvs,
    pinv_bvs_sd,
    pinv_bvs_sd_replan,
    pinv_bvs_sd_zvd,
    pinv_vs,
    qp_vs,
    rns,
    rns_composite,
    shaped_zv,
    shaped_zvd,
    singularity_consistent,
)
from .base import check_gains, control_params

CONTROLLERS: dict[str, ModuleType] = {
    mod.NAME: mod
    for mod in (
        pinv_vs,
        pinv,
        extended_jacobian,
        singularity_consistent,
        rns,
        pinv_bvs,
        pinv_bvs_sd,
        pinv_bvs_sd_replan,
        rns_composite,
        shaped_zv,
        shaped_zvd,
        pinv_bvs_sd_zvd,
        qp_vs,
    )
}


def get_controller(name: str) -> ModuleType:
    """The controller module called ``name``."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise FlexbaseError(f"controller: unknown {name!r}; allowed: {', '.join(CONTROLLERS)}") from None


__all__ = ["CONTROLLERS", "get_controller", "control_params", "check_gains"]
