# Fitting and spec

FIT_STEP_TOLERANCE = 1e-7
"""Step below which a fitted pose has stopped moving: radians for the rotation, target
diagonals for the translation (a fit works in a frame where the target's diagonal is
1). Far below the noise of any scan or tessellation, and far above the round-off of
the distance queries that drive the step."""

CLOUD_STEP_TOLERANCE = 0.1
"""The step that ends the refinement onto a point-cloud target, as a share of the
cloud's spacing (its median distance between neighbours), where that is above
``FIT_STEP_TOLERANCE``: the nearest point jumps from one to the next as the pose
moves, so that shorter steps are that jitter rather than progress."""

ROBUST_SCALE_FLOOR = 1e-6
"""The least scale of a fit's robust loss or trimming, in target diagonals: an exact
copy fits to round-off, where a scale taken from the data would be zero and weigh
every sample out; a millionth of the diagonal is below the noise of any real scan."""

STAGE_STILL_DEG = 1e-4
"""Rotation (degrees) below which a round of a refinement by another method than
newton, together with ``STAGE_STILL_SHIFT``, moved the pose no more: it has converged,
whatever the method's own stopping rule said."""

STAGE_STILL_SHIFT = 10 * ROBUST_SCALE_FLOOR
"""Translation (target diagonals) below which such a round moved the pose no more: ten
robust scale floors, a shift within the noise floor that the robust loss assumes, so
that a further round would weigh the samples alike."""

EQUALLY_GOOD_SLACK = 5e-4
"""Difference of rms (relative to the target's diagonal) within which a distinct pose
fits as well as the best, on top of the ratio ``EQUALLY_GOOD``: on an exact copy the
best pose fits to round-off while a symmetric one differs by the tessellation."""

LEAST_SECONDS = 1e-3
"""The least time limit (seconds) handed to a solve that still has a deadline: a limit
of zero or less would mean none, so the solve gets a moment and stops."""

MIN_DIRECTION_LENGTH = 1e-12
"""The shortest vector (the file's length units) that a spec may give as a direction
(an axis, a normal, an up); shorter ones are refused as zero. Directions are written
at about unit length, so that this is far below any meant one."""

TINY = 1e-300
"""A positive floor for a sum that divides (the total variance of a neighbourhood in a
shape signature): above zero and below any real value, so that a neighbourhood whose
points coincide has a variation of zero rather than a division by zero."""

LINE_SPREAD = 1e-9
"""The second singular value of a point cloud's centred coordinates, relative to its
first, at or below which the cloud lies in one place or on one line and is refused:
round-off of coordinates is about ``1e-16`` of them, any surface patch far above."""

UNIT_NORMAL_SLACK = 1e-3
"""Absolute slack of the lengths of a cloud file's last three columns against 1 (with
``numpy.allclose``'s relative ``1e-5``) within which they are normals: normals written
to three decimals pass, colours or intensities do not."""
