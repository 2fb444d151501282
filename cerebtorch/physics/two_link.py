r"""A two-link throwing arm (shoulder + elbow) and the old names of its swing and window.

The same DH code as the paper's single link (:class:`cerebtorch.physics.arm.SerialArm`), with two
rows. Default arm: upper arm and forearm each 0.25 m and 0.5 kg, uniform rods (so the arm has the
paper arm's 0.5 m reach and 1 kg mass). Angles in the project's mirrored convention: joint 1 is
measured from the horizontal pointing away from the target, joint 2 relative to link 1.

The desired swing is :class:`cerebtorch.physics.swings.TwoLinkSwing`; the good region is
four-dimensional (q₁, q₂, q̇₁, q̇₂), and along the swing the window is, as for one link, a set of
release times, computed exactly by :func:`cerebtorch.physics.window.release_window`.
"""

from __future__ import annotations

from cerebtorch.physics.arm import ArmParams, LinkParams
from cerebtorch.physics.swings import TwoLinkSwing
from cerebtorch.physics.target import TargetParams
from cerebtorch.physics.window import GoodWindow, release_window


def two_link_arm() -> ArmParams:
    """Upper arm and forearm, 0.25 m and 0.5 kg each, uniform rods."""
    return ArmParams(links=[LinkParams(0.25, 0.5), LinkParams(0.25, 0.5)])


ElbowParams = TwoLinkSwing
"""the elbow's part of the two-link swing, now :class:`~cerebtorch.physics.swings.TwoLinkSwing`:
kept for callers not yet moved"""


def two_link_joints(t_s, alpha_per_s, elbow: TwoLinkSwing = TwoLinkSwing()):
    """``elbow.joints(t_s, alpha_per_s)``: kept for callers not yet moved."""
    return elbow.joints(t_s, alpha_per_s)


def two_link_window_at(alpha_per_s: float, target: TargetParams = TargetParams(),
                       elbow: TwoLinkSwing = TwoLinkSwing(), arm_params: ArmParams | None = None) -> GoodWindow:
    """:func:`~cerebtorch.physics.window.release_window` of ``elbow`` on ``arm_params`` (default
    :func:`two_link_arm`) at shoulder gain ``alpha_per_s``: kept for callers not yet moved."""
    return release_window(elbow, two_link_arm() if arm_params is None else arm_params, alpha_per_s, target)
