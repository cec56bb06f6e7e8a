"""Camera and hand-eye calibration in the testbed: printed targets, intrinsics, hand-eye, cached results.

- :mod:`.targets`: ChArUco board and chessboard as textured plates in a scene,
  and their detection in an image;
- :mod:`.views`: board poses in front of a camera and their renders;
- :mod:`.intrinsics`: ``cv2.calibrateCamera`` from rendered views, the table
  registration, and the errors against the scene's true camera;
- :mod:`.hand_eye`: ``cv2.calibrateHandEye`` and the planar robot's
  observable solve;
- :mod:`.cache`: the calibrated camera of a camera configuration, made once.
"""
