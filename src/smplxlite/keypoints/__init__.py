"""2D and 3D keypoints (DESIGN §1, stages 6 and 7): file formats, detector backends and RANSAC triangulation."""

from smplxlite.keypoints.formats import KeypointsError, NoPersonError, SmplParameters
from smplxlite.keypoints.formats import read_annots, read_keypoints3d, read_openpose, read_smpl
from smplxlite.keypoints.formats import write_annots, write_keypoints3d, write_openpose, write_smpl
from smplxlite.keypoints.detectors import AnnotsSettings, KeypointDetector, KeypointSettings
from smplxlite.keypoints.detectors import OnnxWholeBodyDetector, OnnxWholeBodySettings, OpenPoseDetector, OpenPoseSettings
from smplxlite.keypoints.detectors import PrecomputedKeypoints, coco_wholebody_to_ours, detect_chunk, detector_from_settings
from smplxlite.keypoints.triangulation import Triangulation, TriangulationError, TriangulationSettings
from smplxlite.keypoints.triangulation import read_views, reproject, triangulate, triangulate_chunk, triangulate_dlt
