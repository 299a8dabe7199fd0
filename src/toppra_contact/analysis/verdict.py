"""When a simulated run of a plan fails: the tolerances of ``verify`` and the figures they bound.

A simulation report (either engine) has ``max_path_deviation`` (m, the tool point's
largest distance from the planned P(s(t))), ``contact_force_error`` (the largest
relative error of the normal force in contact; MuJoCo's from ``settle`` after each
touch-down), ``contact_lost`` / ``contact_lost_at``, ``contact_missed_at`` (a planned contact
never touched), ``max_penetration`` (m) and
``touchdown_speed`` (m/s, the largest normal speed towards the surface at a
touch-down). :func:`failed_verification` names those beyond their tolerance.
"""

from __future__ import annotations

from typing import Any, Mapping

#: Defaults of verify's tolerances: path deviation (m), relative force error, penetration (m), touch-down speed (m/s).
VERIFY_TOLERANCES: dict[str, float] = {
    "path_deviation": 1e-3,
    "force_error": 0.01,
    "penetration": 1e-4,
    "touchdown_speed": 0.01,
}

#: The report's figure that each tolerance bounds, its name in a warning, and its unit.
BOUNDED: dict[str, tuple[str, str, str]] = {
    "path_deviation": ("max_path_deviation", "path deviation", "m"),
    "force_error": ("contact_force_error", "force error", ""),
    "penetration": ("max_penetration", "penetration", "m"),
    "touchdown_speed": ("touchdown_speed", "touch-down speed", "m/s"),
}


def failed_verification(report: Mapping[str, Any], tolerances: Mapping[str, float] | None = None) -> list[str]:
    """What the simulated run breaks, one phrase each (empty if nothing): figures beyond their tolerance, contact lost."""
    limits = {**VERIFY_TOLERANCES, **(tolerances or {})}
    failed = []
    for name, (key, label, unit) in BOUNDED.items():
        value = report.get(key)
        if value is not None and value > limits[name]:
            unit = f" {unit}" if unit else ""
            failed.append(f"{label} {value:.3g}{unit} > {limits[name]:g}{unit}")
    if report.get("contact_lost"):
        at = report.get("contact_lost_at")
        failed.append("contact lost" + (f" from t = {at:.4f} s" if at is not None else ""))
    if report.get("contact_missed_at") is not None:
        failed.append(f"no touch-down on the contact planned from t = {report['contact_missed_at']:.4f} s")
    return failed
