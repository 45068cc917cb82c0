"""The named choices of a run, each defined once as a :class:`enum.StrEnum`.

A member compares equal to its string (``WeightMode.NORMALIZED == "normalized"``),
so configs, results files and outside scripts keep using plain strings.
Command-line choices, defaults and help are built from these. Touch outcomes
are :class:`core.observation.Outcome`; strategy names come from the strategy
registry (:mod:`core.strategies`).
"""

from __future__ import annotations

from enum import StrEnum


class WeightMode(StrEnum):
    """How hypothesis weights are constrained (see :mod:`core.belief`)."""

    NORMALIZED = "normalized"  # w_i in [0, 1], sum w = 1
    UNNORMALIZED = "unnormalized"  # each w_i in [0, 1], no constraint on the sum


class ProbeKind(StrEnum):
    """Which probe touches: the voxel ray cast or the MuJoCo fingertip."""

    IDEAL = "ideal"
    PHYSICAL = "physical"


class Fingertip(StrEnum):
    """How the physical fingertip is carried."""

    ARM = "arm"  # a 6-DoF arm driven by mink IK
    FLOATING = "floating"  # a free fingertip on a compliant mocap weld


class ObjectMode(StrEnum):
    """Whether the physical object is welded in place or rests free on the table."""

    FIXED = "fixed"
    FREE = "free"


class UpdateMethod(StrEnum):
    """How the weights are re-fitted after a touch (see :func:`core.optimise.update_weights`)."""

    LEAST_CHANGE = "least-change"  # the closest weights that explain the observations
    THESIS = "thesis"  # the thesis's annealed soft-Jaccard SQP
    TEMPERED = "tempered"  # least change from weights tempered by the touch's new evidence


def values(choice: type[StrEnum]) -> tuple[str, ...]:
    """The string values of a choice, in definition order (for argparse ``choices``)."""
    return tuple(member.value for member in choice)


class ObservationKind(StrEnum):
    """What a contact observes."""

    POINT = "point"  # the contact voxel
    PATCH = "patch"  # and a disc of the tangent plane (occupied) with a slab in front (empty)


class TableKnowledge(StrEnum):
    """Whether a run uses the table the object rests on (``--table``; :mod:`core.support`)."""

    KNOWN = "known"  # nothing of the object under the table top, no line up through it
    UNKNOWN = "unknown"  # the table is not used (the default; every run before the option)


class ContactSensing(StrEnum):
    """What the physical probe detects a contact from (``--sensing``)."""

    CONTACT = "contact"  # MuJoCo's fingertip-object normal force and contact point (exact)
    WRENCH = "wrench"  # a wrist force/torque sensor: the net external force on the fingertip
    JOINT_TORQUE = "joint-torque"  # the arm's external joint torques, mapped to a tip force


class Detector(StrEnum):
    """How a force reading becomes a contact (``--detector``)."""

    THRESHOLD = "threshold"  # the reading exceeds the force threshold
    CUSUM = "cusum"  # a one-sided CUSUM of the reading exceeds the threshold


class PriorKind(StrEnum):
    """Where the hypotheses come from: the hand-made generator, or the learned network."""

    GENERATOR = "generator"  # core.hypotheses.generator: a mixture of shape priors
    LEARNED = "learned"  # core.prior.learned: the shipped MC-dropout network (learned extra)


class ArmKind(StrEnum):
    """Which arm carries the fingertip (:mod:`sim.robots`)."""

    BUILTIN = "builtin"  # the project's own 6-DoF arm (scenes/arm.xml)
    PANDA = "panda"  # Franka Emika Panda, 7-DoF, from gymnasium-robotics (robots extra)
    JACO = "jaco"  # Kinova Jaco, 6-DoF, from dm_control (robots extra)
