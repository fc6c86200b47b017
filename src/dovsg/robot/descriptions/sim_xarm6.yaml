# A UFactory xArm6 with its parallel gripper on a round mobile base, as simulated by
# dovsg.sim.sim_robot (pybullet_data's xarm6_with_gripper.urdf). Paper set-up: xArm6 on an
# Agilex Ranger Mini with a RealSense D455 on the wrist; the camera here is D455-like.
# Poses are 4x4 row-major; lengths in metres, angles in radians.
schema: dovsg.robot
version: 1
name: sim-xarm6-mobile
note: >-
  observation_poses[].camera_to_base were computed from the joints by the URDF's forward
  kinematics (dovsg.sim.sim_robot.observation_camera_poses); tests check they still agree.
base_radius_m: 0.25      # footprint of the base (a cylinder in the simulator)
base_height_m: 0.40      # the arm stands on top of it
camera: {fx: 386.0, fy: 386.0, cx: 319.5, cy: 239.5, width: 640, height: 480}
# camera (OpenCV axes) in the gripper flange frame (xarm_gripper_base_link: z = approach,
# y = finger travel): 7 cm off the gripper axis, looking along it, image down = -x of the flange
camera_to_gripper: [[0, -1, 0, 0.07], [1, 0, 0, 0], [0, 0, 1, 0.02], [0, 0, 0, 1]]
arm:
  # stowed while driving: camera forward and 35 degrees down (the centre-mid view)
  home_joints: [0.0, -1.0, -1.0, 0.0, 1.0, 0.0]
  mount: [[1, 0, 0, 0.05], [0, 1, 0, 0], [0, 0, 1, 0.40], [0, 0, 0, 1]]   # arm base in the base frame
  tcp_to_gripper: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.13], [0, 0, 0, 1]]  # between the finger pads
# 9 wrist poses (3 pans x 3 tilts), like the paper's: the views taken on arrival and after
# each manipulation
observation_poses:
  - name: left-level
    joints: [0.7, -1, -1, 0, 0.6, 0]
    camera_to_base: [[0.644215, -0.129996, 0.753716, 0.209701], [-0.764845, -0.109499, 0.634841, 0.134516], [4e-06, -0.98545, -0.169967, 1.20273], [0, 0, 0, 1]]
  - name: left-mid
    joints: [0.7, -1, -1, 0, 1, 0]
    camera_to_base: [[0.644215, -0.413244, 0.643596, 0.238171], [-0.764844, -0.348075, 0.542086, 0.158496], [6e-06, -0.841471, -0.540302, 1.13837], [0, 0, 0, 1]]
  - name: left-low
    joints: [0.7, -1, -1, 0, 1.4, 0]
    camera_to_base: [[0.644216, -0.63125, 0.431867, 0.245227], [-0.764844, -0.531697, 0.363748, 0.164439], [7e-06, -0.564643, -0.825336, 1.06461], [0, 0, 0, 1]]
  - name: centre-level
    joints: [0, -1, -1, 0, 0.6, 0]
    camera_to_base: [[-4e-06, -0.169967, 0.98545, 0.258803], [-1, -4e-06, -4e-06, 2e-06], [4e-06, -0.98545, -0.169967, 1.20273], [0, 0, 0, 1]]
  - name: centre-mid
    joints: [0, -1, -1, 0, 1, 0]
    camera_to_base: [[-3e-06, -0.540302, 0.841471, 0.296027], [-1, -3e-06, -6e-06, 2e-06], [6e-06, -0.841471, -0.540302, 1.13837], [0, 0, 0, 1]]
  - name: centre-low
    joints: [0, -1, -1, 0, 1.4, 0]
    camera_to_base: [[-2e-06, -0.825336, 0.564642, 0.305253], [-1, -2e-06, -7e-06, 1e-06], [7e-06, -0.564642, -0.825335, 1.06461], [0, 0, 0, 1]]
  - name: right-level
    joints: [-0.7, -1, -1, 0, 0.6, 0]
    camera_to_base: [[-0.64422, -0.13, 0.753711, 0.209703], [-0.76484, 0.109493, -0.634847, -0.134513], [4e-06, -0.98545, -0.169967, 1.20273], [0, 0, 0, 1]]
  - name: right-mid
    joints: [-0.7, -1, -1, 0, 1, 0]
    camera_to_base: [[-0.64422, -0.413248, 0.643589, 0.238173], [-0.76484, 0.34807, -0.542095, -0.158494], [6e-06, -0.841471, -0.540303, 1.13837], [0, 0, 0, 1]]
  - name: right-low
    joints: [-0.7, -1, -1, 0, 1.4, 0]
    camera_to_base: [[-0.644219, -0.631253, 0.431858, 0.245229], [-0.764841, 0.531694, -0.363758, -0.164437], [7e-06, -0.564642, -0.825336, 1.06461], [0, 0, 0, 1]]
gripper_width_m: 0.083   # inner opening of the open fingers
reach_m: 0.70            # shoulder (joint 2) to the flange, the xArm6 data sheet's 700 mm
standoff_m: 0.45         # base centre to the edge of what it works on
sim:
  urdf: xarm/xarm6_with_gripper.urdf
  arm_joints: [joint1, joint2, joint3, joint4, joint5, joint6]
  gripper_link: xarm_gripper_base_link
  # the gripper's linkage joints all follow the drive joint (mimic, multiplier 1)
  finger_joints: [drive_joint, left_finger_joint, left_inner_knuckle_joint,
                  right_outer_knuckle_joint, right_finger_joint, right_inner_knuckle_joint]
  finger_links: [left_finger, right_finger]
  finger_open: 0.0
  finger_closed: 0.85
  base_rgba: [0.25, 0.25, 0.28, 1.0]
