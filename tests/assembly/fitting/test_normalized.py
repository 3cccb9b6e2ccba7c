import numpy as np
from scipy.spatial.transform import Rotation

from assembly.fitting.normalized import Normalized


def frame_and_pose():
    rng = np.random.default_rng(0)
    frame = Normalized.of(rng.normal(3.0, 2.0, (50, 3)), rng.normal(-4.0, 5.0, (60, 3)))
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=2).as_matrix()
    pose[:3, 3] = rng.normal(size=3)
    return frame, pose


def test_local_is_the_inverse_of_world():
    frame, pose = frame_and_pose()
    np.testing.assert_allclose(frame.local(frame.world(pose)), pose, atol=1e-12)


def test_the_increments_to_the_world_pose_match_finite_differences():
    frame, pose = frame_and_pose()
    world = frame.world(pose)
    step = 1e-6

    def moved(increment):
        shifted = pose.copy()
        shifted[:3, :3] = Rotation.from_rotvec(increment[3:]).as_matrix() @ pose[:3, :3]
        shifted[:3, 3] += increment[:3]
        out = frame.world(shifted)
        turn = Rotation.from_matrix(out[:3, :3] @ world[:3, :3].T).as_rotvec()
        return np.r_[out[:3, 3] - world[:3, 3], turn]

    numeric = np.stack(
        [(moved(step * e) - moved(-step * e)) / (2 * step) for e in np.eye(6)], axis=1
    )
    np.testing.assert_allclose(frame.increments(pose), numeric, atol=1e-6)
