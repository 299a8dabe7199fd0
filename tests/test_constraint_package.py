"""The constraints package imports its names on first use (PEP 562, constraints/__init__.py)."""

from __future__ import annotations

import pytest

import toppra_contact.constraints as constraints
from toppra_contact.constraints import contact_torque, forces, limits, process


def test_each_name_is_its_modules_own() -> None:
    assert sorted(constraints.__all__) == constraints.__all__
    sources = {"contact_torque": contact_torque, "forces": forces, "limits": limits, "process": process}
    expected = {
        "ContactTorqueConstraint": "contact_torque", "ContactLaw": "forces", "ForceBand": "forces",
        "ForceTable": "forces", "JointAccelerationConstraint": "limits", "JointLimits": "limits",
        "joint_limits": "limits", "ToolSpeed": "process", "ToolSpeedConstraint": "process", "Touchdown": "process",
        "TouchdownConstraint": "process",
    }
    assert constraints.__all__ == sorted(expected)
    for name, module in expected.items():
        assert getattr(constraints, name) is getattr(sources[module], name)


def test_another_name_is_an_attribute_error_naming_the_module_and_the_name() -> None:
    with pytest.raises(AttributeError, match=r"^module 'toppra_contact.constraints' has no attribute 'Nothing'$"):
        constraints.Nothing  # noqa: B018
    assert not hasattr(constraints, "terms_of_nothing")
