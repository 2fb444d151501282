r"""A two-link throwing arm (shoulder + elbow).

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


def two_link_arm() -> ArmParams:
    """Upper arm and forearm, 0.25 m and 0.5 kg each, uniform rods."""
    return ArmParams(links=[LinkParams(0.25, 0.5), LinkParams(0.25, 0.5)])
