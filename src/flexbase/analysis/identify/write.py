"""What ``flexbase identify`` prints and writes: the text report and the identified robot TOML."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ...errors import FlexbaseError
from ...results import store
from ...robots.model import PRESETS, Robot
from .decay import FreeDecay
from .fit import PLATFORM_PARAMS


def report(result, robot: Robot) -> str:
    """The text ``flexbase identify`` prints: estimates +- standard errors, the fit residual and how it was obtained."""
    from ...robots.build import prismatic_mask

    prismatic = prismatic_mask(robot)
    units = {
        "stiffness": ["N/m" if p else "N m/rad" for p in prismatic],
        "damping": ["N s/m" if p else "N m s/rad" for p in prismatic],
    }
    lines = []
    if isinstance(result, FreeDecay):
        lines.append(f"free decay of {result.source}: a decaying sinusoid per base direction (arm held still)")
        for i in range(robot.k):
            lines.append(
                f"  base {i + 1}: f = {result.frequency_hz[i]:.5g} +- {result.frequency_hz_std[i]:.2g} Hz, "
                f"damping ratio {result.damping_ratio[i]:.4g} +- {result.damping_ratio_std[i]:.2g}; with H_b of the "
                f"model: K = {result.stiffness[i, i]:.6g} +- {result.stiffness_std[i, i]:.3g}, "
                f"D = {result.damping[i, i]:.4g} +- {result.damping_std[i, i]:.3g} "
                f"({units['stiffness'][i]}, {units['damping'][i]})"
            )
        lines.append(f"residual rms of the fits: {result.residual_rms:.3g} (m or rad)")
        return "\n".join(lines)
    lines.append(
        f"{result.source}: {result.rows} samples fitted ({'diagonal' if result.diagonal else 'full symmetric'} K_b, "
        f"D_b), Gaussian kernel of {result.width_s:.3g} s standard deviation "
        f"({result.window} samples); {'ab' if 'vb_1' in result.noise_std else 'vb, ab'} and ddq are its derivatives"
    )
    lines.append("  noise std estimated per column: " + ", ".join(f"{c} {v:.2g}" for c, v in result.noise_std.items()))
    for kind, value, std in (
        ("stiffness", result.stiffness, result.stiffness_std),
        ("damping", result.damping, result.damping_std),
    ):
        lines.append(f"{kind} (estimate +- standard error; rows in {', '.join(units[kind])}):")
        for i in range(robot.k):
            lines.append("  " + "  ".join(f"{value[i, j]:12.6g} +- {std[i, j]:<9.2g}" for j in range(robot.k)))
    if result.platform:
        pl = result.platform
        if pl["platform_mass"] is not None:
            lines.append(f"platform mass {pl['platform_mass']:.6g} +- {pl['platform_mass_std']:.2g} kg")
        for (_, i, j) in (param for param in PLATFORM_PARAMS if param[0] == "platform_inertia"):
            if pl["platform_inertia"][i][j] is not None:
                lines.append(f"platform inertia[{i + 1}][{j + 1}] {pl['platform_inertia'][i][j]:.6g} +- "
                             f"{pl['platform_inertia_std'][i][j]:.2g} kg m^2 (about the platform origin)")
        if pl["platform_not_seen"]:
            lines.append("not seen by the base rows of this mount (the model's values kept): "
                         + ", ".join(pl["platform_not_seen"]))
    for combination in result.not_determined:
        lines.append(f"not determined by this log (the model's values kept along it): {combination}")
    condition = "not positive definite" if result.condition_number is None else f"{result.condition_number:.3g}"
    lines.append(
        f"residual rms {result.residual_rms:.3g} (N or N m): its variance is {result.noise_ratio:.2f} times what "
        f"the measurement noise and the filter's error explain"
        f"{' (standard errors scaled up to match)' if result.noise_ratio > 1 else ''}; condition number {condition}"
    )
    return "\n".join(lines)


def check_out(out) -> Path:
    """``--out`` checked before anything is fitted: a ``.toml`` file (a robot TOML) in an existing folder
    (:func:`flexbase.results.store.check_out`)."""
    return store.check_out(out, "file", (".toml",), "a robot TOML")


def write_identified(robot: Robot, result, out, command: str = "flexbase identify") -> Path:
    """Write a robot TOML: ``robot`` with the identified K_b and D_b (an :class:`Identification` or :class:`FreeDecay`).

    A preset becomes ``preset = NAME`` with one ``[[base]]`` table per direction; a robot TOML is copied with its
    ``[[base]]`` rows replaced (its ``urdf`` path made to work from the new file's folder).  The file is written
    whole or not at all (:func:`flexbase.results.io.atomic`: a full disk leaves no partial file).

    Returns
    -------
    Path
        The file written.
    """
    import tomli_w

    from ...files import read_toml
    from ...results.io import atomic

    out = check_out(out)
    rows = [{"stiffness": result.stiffness[i].tolist(), "damping": result.damping[i].tolist()} for i in range(robot.k)]
    data = {"preset": robot.name}
    if robot.name not in PRESETS:
        source = Path(robot.name)
        data = read_toml(source, "robot")
    if "preset" in data:
        data = {"preset": data["preset"], "base": rows}
    else:
        urdf = str(data["urdf"])
        if not Path(urdf).is_absolute() and ":" not in urdf:
            data["urdf"] = os.path.relpath((source.parent / urdf).resolve(), out.resolve().parent)
        if "mount" in data:  # SPEC section 7: the mount's k x k matrices
            data["mount"].update(stiffness=result.stiffness.tolist(), damping=result.damping.tolist())
            platform = getattr(result, "platform", None)
            if platform:  # the identified entries over the model's
                if platform["platform_mass"] is not None:
                    data["mount"]["mass"] = platform["platform_mass"]
                inertia = robot.mount.inertia.copy()
                fitted = np.array(platform["platform_inertia"], dtype=float)
                inertia[np.isfinite(fitted)] = fitted[np.isfinite(fitted)]
                data["mount"]["inertia"] = inertia.tolist()
        else:
            data["base"] = [{**old, **new} for old, new in zip(data["base"], rows)]
    platform = getattr(result, "platform", None)
    header = (
        f"# {Path(robot.name).name} with the mount identified by {command} from {result.source}\n"
        + (f"# platform: {platform}\n" if platform else "") +
        f"# stiffness std: {np.asarray(result.stiffness_std).tolist()}\n# damping std: "
        f"{np.asarray(result.damping_std).tolist()}\n"
        + "".join(f"# not determined by the log (the model's values kept): {c}\n"
                  for c in getattr(result, "not_determined", []))
    )
    try:
        with atomic(out) as tmp:
            tmp.write_text(header + tomli_w.dumps(data))
    except OSError as exc:
        raise FlexbaseError(f"--out: cannot write {out}: {exc.strerror}; nothing written") from None
    return out
