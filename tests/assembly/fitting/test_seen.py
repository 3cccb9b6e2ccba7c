import numpy as np
from scipy.spatial.transform import Rotation

from assembly.fitting.precision import Precision
from assembly.fitting.seen import _inverted


def test_the_inverse_pose_increment_matches_finite_differences():
    rng = np.random.default_rng(0)
    part_from_world = np.eye(4)
    part_from_world[:3, :3] = Rotation.random(random_state=1).as_matrix()
    part_from_world[:3, 3] = rng.normal(scale=5.0, size=3)
    world_from_part = np.linalg.inv(part_from_world)
    step = 1e-6

    def inverse_moved(increment):
        """The increment of the inverse pose ``(6,)`` when ``part_from_world`` moves."""
        moved = part_from_world.copy()
        moved[:3, :3] = Rotation.from_rotvec(increment[3:]).as_matrix() @ moved[:3, :3]
        moved[:3, 3] += increment[:3]
        inverse = np.linalg.inv(moved)
        turn = Rotation.from_matrix(inverse[:3, :3] @ world_from_part[:3, :3].T).as_rotvec()
        return np.r_[inverse[:3, 3] - world_from_part[:3, 3], turn]

    numeric = np.stack(
        [(inverse_moved(step * e) - inverse_moved(-step * e)) / (2 * step) for e in np.eye(6)],
        axis=1,
    )
    known = Precision(1.0, np.eye(6), np.zeros((0, 6)), np.zeros(6))
    jacobian_squared = _inverted(known, world_from_part, part_from_world).covariance
    np.testing.assert_allclose(jacobian_squared, numeric @ numeric.T, atol=1e-6)
    spin = Precision(1.0, np.eye(6), np.eye(6)[[5]], np.zeros(6))
    free = _inverted(spin, world_from_part, part_from_world).free[0]
    np.testing.assert_allclose(
        np.abs(free @ (numeric @ np.eye(6)[5])), np.linalg.norm(numeric[:, 5])
    )
