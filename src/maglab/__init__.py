"""maglab: from a magnetic-levitation rig's measurements to a running digital controller.

Conventions (see docs/conventions.md): SI units everywhere; ``z`` is the gap between the
magnet face and the top of the ball, growing downward; the magnetic force ``F`` is the
magnitude of the upward attraction, so ``m z'' = m g - F(i, z)``.
"""

__version__ = "0.1.0"
