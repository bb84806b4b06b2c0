"""The articulated Robotiq grippers (2F-85, 3-Finger) in every engine: `--gripper-model robotiq`.

The parametric hand (backends/grippers.py) keeps every engine comparable; this package answers the question a
user asks first, whether the real gripper holds the object. Engine-neutral parts live here: where the model
files are (`models`), their kinematics read from the URDF (`kinematics`), the hand pose for a grasp with its
collision check (`placement`), the pad-force calibration of each engine's actuator (`calibration`) and the
mixin every engine's articulated backend shares (`hand`). One module per engine (`<engine>_hand`) builds the
hand with that engine's own mechanism for the linkage; engines are imported only there.
"""
