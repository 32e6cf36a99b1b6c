"""The tracking methods by name, their parameter groups and `make_tracker`: the one place the node
and every benchmark build a tracker; no ROS.

- `ekf`: the paper's tracker with this project's additions (multilevel model, innovation checks and
  corrections, straight-limb priors): acquisition, EKF adjustment, Mahalanobis labelling;
- `paper`: the paper's tracker alone (the 10-part model, no innovation check, no straight-limb priors);
- `fit`: the whole-body skeleton fit to the hull, and to the silhouettes when views are given.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from voxpose_tracker.contract import Tracker
from voxpose_tracker.ekf.acquisition import AcquisitionParams
from voxpose_tracker.ekf.body_model import ModelParams
from voxpose_tracker.ekf.filter import NoiseParams
from voxpose_tracker.ekf.params import EkfParams, paper_params
from voxpose_tracker.ekf.tracker import EkfTracker
from voxpose_tracker.fit.params import FitParams, FitTrackerParams
from voxpose_tracker.fit.tracker import FitTracker
from voxpose_tracker.head import HeadParams
from voxpose_tracker.plausibility import PlausibilityParams

METHODS = ("ekf", "paper", "fit")
DEFAULT_METHOD = "fit"

_EKF_GROUPS: tuple[tuple[str, type], ...] = (("tracker", EkfParams), ("acquisition", AcquisitionParams),
                                             ("model", ModelParams), ("noise", NoiseParams),
                                             ("hull", PlausibilityParams))
# method -> (parameter prefix, dataclass): what a node declares for the method (every method: `hull`,
# what one person's grid and pose can be)
PARAM_GROUPS: dict[str, tuple[tuple[str, type], ...]] = {
    "ekf": _EKF_GROUPS,
    "paper": _EKF_GROUPS,
    "fit": (("fit_tracker", FitTrackerParams), ("fit", FitParams), ("acquisition", HeadParams),
            ("hull", PlausibilityParams)),
}
_PRESETS: dict[str, dict[str, Callable[[], Any]]] = {"paper": {"tracker": paper_params}}


def check_method(method: str) -> None:
    """ValueError naming the methods when `method` is not one."""
    if method not in METHODS:
        raise ValueError(f"unknown tracking method {method!r} (one of {', '.join(METHODS)})")


def default_params(method: str) -> dict[str, Any]:
    """The method's parameter objects at their defaults, by prefix."""
    check_method(method)
    presets = _PRESETS.get(method, {})
    return {prefix: presets[prefix]() if prefix in presets else cls() for prefix, cls in PARAM_GROUPS[method]}


def with_overrides(params: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Copies of the parameter objects with `overrides` ("field" or "prefix.field" -> value) applied;
    ValueError for a name no group has."""
    out = {prefix: dataclasses.replace(obj) for prefix, obj in params.items()}
    for key, value in overrides.items():
        prefix, _, name = key.rpartition(".")
        targets = [p for p in out if (not prefix or p == prefix) and hasattr(out[p], name)]
        if not targets:
            raise ValueError(f"no parameter {key!r} in {', '.join(out)}")
        setattr(out[targets[0]], name, value)
    return out


def make_tracker(method: str, params: Mapping[str, Any] | None = None) -> Tracker:
    """A tracker of `method` with its parameter objects by prefix (missing ones: the defaults)."""
    p = default_params(method)
    p.update(params or {})
    if method == "fit":
        return FitTracker(p["fit_tracker"], p["fit"], p["acquisition"], p["hull"])
    return EkfTracker(p["tracker"], p["acquisition"], p["model"], p["noise"], p["hull"])
