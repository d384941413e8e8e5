#!/usr/bin/env python3
"""Writes the BVH files of the rigs corpus (tests/rigs/*.bvh).

Each rig below is the HIERARCHY of a real file or of a family's published
naming (see manifest.json for where each comes from and under what licence);
the MOTION is generated here (frame 1 is the rest pose, then small
deterministic rotations about it and a slow walk of the root), so that no third-party motion is committed.

Spec lines: two spaces of indent per level, then `name x y z` (the OFFSET);
`*` is an End Site. The root gets 6 channels, every other joint 3, in the
order ZXY, unless OPTS gives a rig its source's channel lists (position
channels of a joint other than the root repeat its OFFSET on every frame).

Run from the repository root: python3 tests/rigs/gen.py
"""
import math
import os

FRAMES = 24
FRAME_TIME = 1.0 / 30.0

RIGS = {}

RIGS["biovision_louise"] = """
Hips 0 0 0
  Chest 0 30.833075 0
    Neck 0 23.115997 0
      Head 0 10.266666 0
        * 0 15.866669 0
    LeftCollar 0 23.115997 0
      LeftShoulder 18.666668 0 0
        LeftElbow 25.298601 0 0
          LeftWrist 27.056377 0 0
            * 0 -14.000002 0
    RightCollar 0 23.115997 0
      RightShoulder -18.666668 0 0
        RightElbow -25.298601 0 0
          RightWrist -27.056377 0 0
            * 0 -14.000002 0
  LeftHip 11.2 0 0
    LeftKnee 0 -43.871983 0
      LeftAnkle 0 -44.48835 0
        * 0 -4.666667 15.866669
  RightHip -11.2 0 0
    RightKnee 0 -43.871983 0
      RightAnkle 0 -44.48835 0
        * 0 -4.666667 15.866669
"""

RIGS["cmu_cgspeed"] = """
Hips 0 0 0
  LHipJoint 0 0 0
    LeftUpLeg 1.64549 -1.70879 0.84566
      LeftLeg 2.24963 -6.18082 0
        LeftFoot 2.71775 -7.46697 0
          LeftToeBase 0.18768 -0.51564 2.24737
            * 0 0 1.15935
  RHipJoint 0 0 0
    RightUpLeg -1.5883 -1.70879 0.84566
      RightLeg -2.25006 -6.18201 0
        RightFoot -2.72829 -7.49593 0
          RightToeBase -0.21541 -0.59185 2.10643
            * 0 0 1.09838
  LowerBack 0 0 0
    Spine 0.03142 2.10496 -0.11038
      Spine1 -0.01863 2.10897 -0.06956
        Neck 0 0 0
          Neck1 -0.02267 1.73238 0.00451
            Head -0.05808 1.54724 -0.61749
              * -0.01396 1.71468 -0.21082
        LeftShoulder 0 0 0
          LeftArm 3.44898 0.50298 0.2192
            LeftForeArm 5.41917 0 0
              LeftHand 2.44373 0 0
                LeftFingerBase 0 0 0
                  LeftHandIndex1 0.7275 0 0
                    * 0.58653 0 0
                LThumb 0 0 0
                  * 0.59549 0 0.59549
        RightShoulder 0 0 0
          RightArm -3.23015 0.5583 0.31051
            RightForeArm -5.58976 -0.0001 0.00014
              RightHand -2.4806 0 0
                RightFingerBase 0 0 0
                  RightHandIndex1 -0.81601 0 0
                    * -0.65789 0 0
                RThumb 0 0 0
                  * -0.66793 0 0.66793
"""

RIGS["cmu_daz"] = """
hip 0 0 0
  abdomen 0 20.6881 -0.73152
    chest 0 11.7043 -0.48768
      neck 0 22.1894 -2.19456
        head -0.24384 7.07133 1.2192
          leftEye 4.14528 8.04674 8.04672
            * 1 0 0
          rightEye -3.6576 8.04674 8.04672
            * 1 0 0
      rCollar -2.68224 19.2634 -4.8768
        rShldr -8.77824 -1.95073 1.46304
          rForeArm -28.1742 -1.7115 0.48768
            rHand -22.5879 0.773209 7.07136
              rThumb1 -1.2192 -0.487915 3.41376
                rThumb2 -3.37035 -0.52449 3.41376
                  * -1.78271 -1.18214 1.43049
              rIndex1 -7.75947 0.938293 5.60832
                rIndex2 -2.54057 -0.884171 1.56538
                  * -1.62519 -0.234802 1.16502
              rMid1 -8.24714 1.18213 3.41376
                rMid2 -3.10165 -0.590103 1.0647
                  * -2.48547 -0.328903 0.83742
              rRing1 -8.82822 0.546677 1.51678
                rRing2 -2.60934 -0.819778 -0.0198488
                  * -2.33842 -0.294052 0.168128
              rPinky1 -8.27202 -0.0477905 -0.4584
                rPinky2 -1.82734 -0.647385 -0.700984
                  * -1.69225 -0.51767 -0.607171
      lCollar 2.68224 19.2634 -4.8768
        lShldr 8.77824 -1.95073 1.46304
          lForeArm 28.1742 -1.7115 0.48768
            lHand 22.5879 0.773209 7.07136
              lThumb1 1.2192 -0.487915 3.41376
                lThumb2 3.37035 -0.52449 3.41376
                  * 1.78271 -1.18214 1.43049
              lIndex1 7.75947 0.938293 5.60832
                lIndex2 2.54057 -0.884171 1.56538
                  * 1.62519 -0.234802 1.16502
              lMid1 8.24714 1.18213 3.41376
                lMid2 3.10165 -0.590103 1.0647
                  * 2.48547 -0.328903 0.83742
              lRing1 8.82822 0.546677 1.51678
                lRing2 2.60934 -0.819778 -0.0198488
                  * 2.33842 -0.294052 0.168128
              lPinky1 8.27202 -0.0477905 -0.4584
                lPinky2 1.82734 -0.647385 -0.700984
                  * 1.69225 -0.51767 -0.607171
  rButtock -8.77824 4.35084 1.2192
    rThigh 0 -1.70687 -2.19456
      rShin 0 -36.8199 0.73152
        rFoot 0.73152 -45.1104 -5.12064
          * -1.1221 -3.69964 12.103
  lButtock 8.77824 4.35084 1.2192
    lThigh 0 -1.70687 -2.19456
      lShin 0 -36.8199 0.73152
        lFoot -0.73152 -45.1104 -5.12064
          * 1.1221 -3.69964 12.103
"""

# Cut: the face joints are reduced to the tongue and the eyes, and each hand
# to its index and middle fingers (the kept joints are as in the file).
RIGS["makehuman_cmu_hybrid"] = """
Hips 0 8.742817 0.132042
  __LHipJoint 0 0.797708 -0.387333
    LHipJoint 0 -0.797708 0.387333
      LeftUpLeg 1.013817 -0.080867 -0.082738
        LeftLeg 0.411021 -3.909496 0.324487
          LeftFoot 0.380988 -4.055525 -0.146996
            LeftToeBase 0.139587 -0.446151 1.307879
              * 0.01611662 -0.02477026 0.18097067
  LowerBack 0 0.797708 -0.387333
    Spine 0 1.413133 0.171492
      Spine1 0 1.439192 -0.1032
        __LeftShoulder 0 1.749783 0.238133
          LeftShoulder 0.227362 -0.711566 0.165075
            LeftArm 1.473033 -0.226675 -0.023096
              LeftForeArm 1.613113 -1.805946 0.00815
                LeftHand 1.219654 -1.242292 1.631787
                  metacarpal1.L 0.107112 -0.156708 0.260654
                    finger2-1.L 0.170596 -0.24915 0.683021
                      finger2-2.L 0.033466 -0.150733 0.207083
                        finger2-3.L -0.005637 -0.162925 0.163396
                          * -0.0366745 -0.20158339 0.17573357
                  metacarpal2.L 0.107112 -0.156708 0.260654
                    finger3-1.L 0.333233 -0.358058 0.50475
                      finger3-2.L 0.072066 -0.259625 0.20452
                        finger3-3.L 0.026601 -0.215121 0.171142
                          * -0.0019960403 -0.22535837 0.14838314
        Neck 0 1.749783 0.238133
          Neck1 0 0.50435 0.195871
            Head 0 0.50435 0.195871
              __tongue01 0 1.479859 -0.069342
                tongue01 0 -1.75585 0.316017
                  * 0 0.03666687 0.2886501
              __eye.L 0 1.479859 -0.069342
                eye.L 0.288938 -1.093012 0.807254
                  * 0.017766625 -0.029533386 0.3797791
              __eye.R 0 1.479859 -0.069342
                eye.R -0.288938 -1.093012 0.807254
                  * -0.017766625 -0.029533386 0.3797791
        __RightShoulder 0 1.749783 0.238133
          RightShoulder -0.227362 -0.711566 0.165075
            RightArm -1.473033 -0.226675 -0.023096
              RightForeArm -1.613113 -1.805946 0.00815
                RightHand -1.219654 -1.242292 1.631787
                  metacarpal1.R -0.107112 -0.156708 0.260654
                    finger2-1.R -0.170596 -0.24915 0.683021
                      finger2-2.R -0.033466 -0.150733 0.207083
                        finger2-3.R 0.005637 -0.162925 0.163396
                          * 0.0366745 -0.20158339 0.17573357
                  metacarpal2.R -0.107112 -0.156708 0.260654
                    finger3-1.R -0.333233 -0.358058 0.50475
                      finger3-2.R -0.072066 -0.259625 0.20452
                        finger3-3.R -0.026601 -0.215121 0.171142
                          * 0.0019960403 -0.22535837 0.14838314
  __RHipJoint 0 0.797708 -0.387333
    RHipJoint 0 -0.797708 0.387333
      RightUpLeg -1.013817 -0.080867 -0.082738
        RightLeg -0.411021 -3.909496 0.324487
          RightFoot -0.380988 -4.055525 -0.146996
            RightToeBase -0.139587 -0.446151 1.307879
              * -0.01611662 -0.02477026 0.18097067
"""

RIGS["t2m_humanml3d"] = """
Hips -0.001795 -0.223333 0.028219
  LeftUpLeg 0.06952 -0.091406 -0.006815
    LeftLeg 0.034277 -0.375199 -0.004496
      LeftFoot -0.013596 -0.397961 -0.043693
        LeftToe 0.026358 -0.055791 0.119288
          * 0 0 0
  RightUpLeg -0.06767 -0.090522 -0.00432
    RightLeg -0.03829 -0.382569 -0.00885
      RightFoot 0.015774 -0.398415 -0.042312
        RightToe -0.025372 -0.048144 0.123348
          * 0 0 0
  Spine -0.002533 0.108963 -0.026696
    Spine1 0.005487 0.13518 0.001092
      Spine2 0.001457 0.052922 0.025425
        Neck -0.002778 0.21387 -0.042857
          Head 0.005152 0.06497 0.051349
            * 0 0 0
        LeftShoulder 0.078845 0.121749 -0.03409
          LeftArm 0.090977 0.030469 -0.008868
            LeftForeArm 0.259612 -0.012772 -0.027456
              LeftHand 0.249234 0.008986 -0.001171
                * 0 0 0
        RightShoulder -0.081759 0.118833 -0.038615
          RightArm -0.096012 0.032551 -0.009143
            RightForeArm -0.253742 -0.013329 -0.021401
              RightHand -0.255298 0.007772 -0.005559
                * 0 0 0
"""

# Text-to-motion output renamed so that the thigh is LeftLeg and the shin
# LeftShin (issue 11); offsets of t2m_humanml3d.
RIGS["t2m_leftshin"] = """
Hips 0 0.95 0
  LeftLeg 0.06952 -0.091406 -0.006815
    LeftShin 0.034277 -0.375199 -0.004496
      LeftFoot -0.013596 -0.397961 -0.043693
        LeftToe 0.026358 -0.055791 0.119288
          * 0 0 0
  RightLeg -0.06767 -0.090522 -0.00432
    RightShin -0.03829 -0.382569 -0.00885
      RightFoot 0.015774 -0.398415 -0.042312
        RightToe -0.025372 -0.048144 0.123348
          * 0 0 0
  Spine -0.002533 0.108963 -0.026696
    Spine1 0.005487 0.13518 0.001092
      Chest 0.001457 0.052922 0.025425
        Neck -0.002778 0.21387 -0.042857
          Head 0.005152 0.06497 0.051349
            * 0 0 0
        LeftShoulder 0.078845 0.121749 -0.03409
          LeftArm 0.090977 0.030469 -0.008868
            LeftForeArm 0.259612 -0.012772 -0.027456
              LeftHand 0.249234 0.008986 -0.001171
                * 0 0 0
        RightShoulder -0.081759 0.118833 -0.038615
          RightArm -0.096012 0.032551 -0.009143
            RightForeArm -0.253742 -0.013329 -0.021401
              RightHand -0.255298 0.007772 -0.005559
                * 0 0 0
"""

# smpl2bvh: SMPL's 24 joints with its names and parents. The offsets are our
# own round values for an adult of about 1.75 m (metres), NOT those of the
# SMPL model, whose licence does not allow redistributing its data.
RIGS["smpl_smpl2bvh"] = """
pelvis 0 0.93 0
  left_hip 0.085 -0.08 0
    left_knee 0.01 -0.39 0.01
      left_ankle 0 -0.41 -0.03
        left_foot 0.01 -0.06 0.13
          * 0 0 0
  right_hip -0.085 -0.08 0
    right_knee -0.01 -0.39 0.01
      right_ankle 0 -0.41 -0.03
        right_foot -0.01 -0.06 0.13
          * 0 0 0
  spine1 0 0.11 -0.02
    spine2 0 0.13 0
      spine3 0 0.06 0.02
        neck 0 0.21 -0.03
          head 0 0.08 0.04
            * 0 0 0
        left_collar 0.07 0.12 -0.03
          left_shoulder 0.1 0.03 -0.01
            left_elbow 0.26 0 -0.02
              left_wrist 0.25 0 0
                left_palm 0.09 -0.01 -0.01
                  * 0 0 0
        right_collar -0.07 0.12 -0.03
          right_shoulder -0.1 0.03 -0.01
            right_elbow -0.26 0 -0.02
              right_wrist -0.25 0 0
                right_palm -0.09 -0.01 -0.01
                  * 0 0 0
"""

# The Unreal Engine mannequin's bone names (cm); hands cut to the middle
# finger, twist bones cut.
RIGS["unreal_mannequin"] = """
root 0 0 0
  pelvis 0 96.75 0
    spine_01 0 10.8 0
      spine_02 0 18.8 0
        spine_03 0 13.0 0
          neck_01 0 16.5 -1.5
            head 0 9.3 2.0
              * 0 18.0 0
          clavicle_l 3.8 10.0 -1.0
            upperarm_l 15.8 0 -1.0
              lowerarm_l 30.3 0 0
                hand_l 26.9 0 0
                  middle_01_l 12.2 0 0
                    * 3.5 0 0
          clavicle_r -3.8 10.0 -1.0
            upperarm_r -15.8 0 -1.0
              lowerarm_r -30.3 0 0
                hand_r -26.9 0 0
                  middle_01_r -12.2 0 0
                    * -3.5 0 0
    thigh_l 9.0 -1.0 0
      calf_l 0 -42.6 0
        foot_l 0 -40.2 0
          ball_l 0 -10.4 13.6
            * 0 0 0
    thigh_r -9.0 -1.0 0
      calf_r 0 -42.6 0
        foot_r 0 -40.2 0
          ball_r 0 -10.4 13.6
            * 0 0 0
"""

# Unity's humanoid bone names (Chest and UpperChest; the neck hangs from
# UpperChest).
RIGS["unity_humanoid"] = """
Hips 0 102.97 0
  LeftUpperLeg 9.18 -6.46 0
    LeftLowerLeg 0 -46.24 0
      LeftFoot 0 -41.93 0
        LeftToes 0 -6.45 13.35
          * 0 0 4.0
  RightUpperLeg -9.18 -6.46 0
    RightLowerLeg 0 -46.24 0
      RightFoot 0 -41.93 0
        RightToes 0 -6.45 13.35
          * 0 0 4.0
  Spine 0 9.5 0
    Chest 0 11.2 0
      UpperChest 0 12.0 0
        Neck 0 14.8 0
          Head 0 9.4 0
            * 0 17.0 0
        LeftShoulder 3.0 10.5 0
          LeftUpperArm 13.1 0 0
            LeftLowerArm 27.3 0 0
              LeftHand 24.9 0 0
                * 10.0 0 0
        RightShoulder -3.0 10.5 0
          RightUpperArm -13.1 0 0
            RightLowerArm -27.3 0 0
              RightHand -24.9 0 0
                * -10.0 0 0
"""

# Rokoko Studio's Newton skeleton names as DADIU-2019-Team-4/MoMa's
# BoneType.cs lists them (Spine1..Spine4, LeftThigh/LeftShin, LeftToe and
# LeftToeTip), cm.
RIGS["rokoko_newton"] = """
Hips 0 98.0 0
  LeftThigh 9.0 -5.0 0
    LeftShin 0 -44.0 0
      LeftFoot 0 -42.0 0
        LeftToe 0 -7.0 13.0
          LeftToeTip 0 0 6.0
            * 0 0 0
  RightThigh -9.0 -5.0 0
    RightShin 0 -44.0 0
      RightFoot 0 -42.0 0
        RightToe 0 -7.0 13.0
          RightToeTip 0 0 6.0
            * 0 0 0
  Spine1 0 9.0 0
    Spine2 0 9.0 0
      Spine3 0 9.0 0
        Spine4 0 9.0 0
          Neck 0 17.0 0
            Head 0 10.0 0
              * 0 18.0 0
          LeftShoulder 3.0 12.0 0
            LeftArm 14.0 0 0
              LeftForeArm 28.0 0 0
                LeftHand 25.0 0 0
                  * 9.0 0 0
          RightShoulder -3.0 12.0 0
            RightArm -14.0 0 0
              RightForeArm -28.0 0 0
                RightHand -25.0 0 0
                  * -9.0 0 0
"""

# Perception Neuron (Axis Neuron): the hierarchy of the BVH header in
# demzou/rusalka-server's server-local.js (Axis Neuron's default skeleton,
# with displacement: six channels per joint, YXZ). The feet end in End
# Sites of length (no toe joint); hands with InHand joints.
RIGS["axis_neuron"] = """
Hips 0 105.85 0
  RightUpLeg -11.5 -1.85 0
    RightLeg 0 -48 0
      RightFoot 0 -48 0
        * 0 -8 19.6
  LeftUpLeg 11.5 -1.85 0
    LeftLeg 0 -48 0
      LeftFoot 0 -48 0
        * 0 -8 19.6
  Spine 0 16.654 0
    Spine1 0 11.312 0
      Spine2 0 11.78 0
        Spine3 0 11.312 0
          Neck 0 12.091 0
            Head 0 9 0
              * 0 18 0
          RightShoulder -3.5 8.061 0
            RightArm -14 0 0
              RightForeArm -29 0 0
                RightHand -28 0 0
                  RightHandThumb1 -2.702 0.206 3.388\n                    RightHandThumb2 -3.998 0 0\n                      RightHandThumb3 -2.778 0 0\n                        * -2.382 0 0\n                  RightInHandIndex -3.5 0.552 2.148\n                    RightHandIndex1 -5.664 -0.099 1.085\n                      RightHandIndex2 -3.93 0 0\n                        RightHandIndex3 -2.228 0 0\n                          * -1.96 0 0\n                  RightInHandMiddle -3.672 0.562 0.822\n                    RightHandMiddle1 -5.618 -0.091 0.341\n                      RightHandMiddle2 -4.288 0 0\n                        RightHandMiddle3 -2.688 0 0\n                          * -2.144 0 0\n                  RightInHandRing -3.654 0.584 -0.14\n                    RightHandRing1 -5.032 -0.024 -0.52\n                      RightHandRing2 -3.737 0 0\n                        RightHandRing3 -2.593 0 0\n                          * -2.016 0 0\n                  RightInHandPinky -3.432 0.51 -1.305\n                    RightHandPinky1 -4.496 -0.024 -1.184\n                      RightHandPinky2 -2.993 0 0\n                        RightHandPinky3 -1.891 0 0\n                          * -1.786 0 0
          LeftShoulder 3.5 8.061 0
            LeftArm 14 0 0
              LeftForeArm 29 0 0
                LeftHand 28 0 0
                  LeftHandThumb1 2.702 0.206 3.388\n                    LeftHandThumb2 3.998 0 0\n                      LeftHandThumb3 2.778 0 0\n                        * 2.382 0 0\n                  LeftInHandIndex 3.5 0.552 2.148\n                    LeftHandIndex1 5.664 -0.099 1.085\n                      LeftHandIndex2 3.93 0 0\n                        LeftHandIndex3 2.228 0 0\n                          * 1.96 0 0\n                  LeftInHandMiddle 3.672 0.562 0.822\n                    LeftHandMiddle1 5.618 -0.091 0.341\n                      LeftHandMiddle2 4.288 0 0\n                        LeftHandMiddle3 2.688 0 0\n                          * 2.144 0 0\n                  LeftInHandRing 3.654 0.584 -0.14\n                    LeftHandRing1 5.032 -0.024 -0.52\n                      LeftHandRing2 3.737 0 0\n                        LeftHandRing3 2.593 0 0\n                          * 2.016 0 0\n                  LeftInHandPinky 3.432 0.51 -1.305\n                    LeftHandPinky1 4.496 -0.024 -1.184\n                      LeftHandPinky2 2.993 0 0\n                        LeftHandPinky3 1.891 0 0\n                          * 1.786 0 0
"""

# 3ds Max Biped names as in Truebones packs, spaces written as underscores
# ("Bip01_L_Thigh"): the thighs
# hang from the pelvis, the clavicles from the neck.
RIGS["biped_truebones"] = """
Bip01 0 0 0
  Bip01_Pelvis 0 95.0 0
    Bip01_Spine 0 9.0 0
      Bip01_Spine1 0 12.0 0
        Bip01_Spine2 0 12.0 0
          Bip01_Neck 0 16.0 0
            Bip01_Head 0 8.0 0
              Bip01_HeadNub 0 18.0 0
                * 0 0 0
            Bip01_L_Clavicle 3.0 0 0
              Bip01_L_UpperArm 14.0 0 0
                Bip01_L_Forearm 28.0 0 0
                  Bip01_L_Hand 25.0 0 0
                    Bip01_L_Finger2 9.5 0 0
                      * 4.0 0 0
            Bip01_R_Clavicle -3.0 0 0
              Bip01_R_UpperArm -14.0 0 0
                Bip01_R_Forearm -28.0 0 0
                  Bip01_R_Hand -25.0 0 0
                    Bip01_R_Finger2 -9.5 0 0
                      * -4.0 0 0
    Bip01_L_Thigh 9.0 -2.0 0
      Bip01_L_Calf 0 -43.0 0
        Bip01_L_Foot 0 -42.0 0
          Bip01_L_Toe0 0 -7.0 13.0
            Bip01_L_Toe0Nub 0 0 5.0
              * 0 0 0
    Bip01_R_Thigh -9.0 -2.0 0
      Bip01_R_Calf 0 -43.0 0
        Bip01_R_Foot 0 -42.0 0
          Bip01_R_Toe0 0 -7.0 13.0
            Bip01_R_Toe0Nub 0 0 5.0
              * 0 0 0
"""

# Mixamo: the hierarchy of 20tab/bvh-python's tests/test_freebvh.bvh (a
# Mixamo export: HeadTop_End and the eyes as joints ending in zero-length
# End Sites, the toes ending in the End Site of ToeBase; channels ZYX).
RIGS["biped_spaced"] = RIGS["biped_truebones"].replace("_", " ")

RIGS["mixamo"] = """
mixamorig:Hips 0 0 0
  mixamorig:Spine 0 9.9235 -1.2273
    mixamorig:Spine1 -0.0001 11.6455 -1.4224
      mixamorig:Spine2 0.0001 13.3602 -1.6265
        mixamorig:Neck 0 15.0325 0.7929
          mixamorig:Head 0 10.3218 3.1424
            mixamorig:HeadTop_End 0.0002 18.4747 6.6364
              * 0 0 0
            mixamorig:LeftEye 2.9479 7.6817 9.1207
              * 0 0 0
            mixamorig:RightEye -2.9445 7.6817 9.1205
              * 0 0 0
        mixamorig:LeftShoulder 6.1059 9.1104 0.7056
          mixamorig:LeftArm 12.6532 -0.3431 -2.6009
            mixamorig:LeftForeArm 27.3517 -0.9645 -1.4034
              mixamorig:LeftHand 27.5619 -0.7072 1.55
                mixamorig:LeftHandMiddle1 12.663 -1.3962 0.9548
                  mixamorig:LeftHandMiddle2 3.6093 -0.1669 0.0778
                    mixamorig:LeftHandMiddle3 3.4004 -0.6274 0.1148
                      * 3.6205 -0.6493 0.1199
                mixamorig:LeftHandThumb1 3.3268 -2.0474 3.579
                  mixamorig:LeftHandThumb2 3.489 -1.4806 2.8548
                    mixamorig:LeftHandThumb3 3.4086 -1.7658 2.1133
                      * 2.7231 -1.1597 1.7903
                mixamorig:LeftHandIndex1 11.9722 -1.1061 3.7324
                  mixamorig:LeftHandIndex2 3.8387 -0.6406 -0.031
                    mixamorig:LeftHandIndex3 3.3346 -0.7374 -0.0133
                      * 2.9714 -0.803 0.0009
                mixamorig:LeftHandRing1 12.1659 -1.6805 -1.2769
                  mixamorig:LeftHandRing2 3.5925 -0.2366 -0.0771
                    mixamorig:LeftHandRing3 3.2906 -0.3266 -0.0615
                      * 3.5423 -0.9211 -0.02
                mixamorig:LeftHandPinky1 11.0508 -2.1872 -3.804
                  mixamorig:LeftHandPinky2 4.1236 -0.3047 0.1212
                    mixamorig:LeftHandPinky3 2.5805 -0.2597 0.0823
                      * 2.9027 -0.3379 0.0963
        mixamorig:RightShoulder -6.1057 9.1105 0.7056
          mixamorig:RightArm -12.6532 -0.3429 -2.6009
            mixamorig:RightForeArm -27.3518 -0.9642 -1.4034
              mixamorig:RightHand -27.5619 -0.7068 1.5501
                mixamorig:RightHandMiddle1 -12.663 -1.396 0.9549
                  mixamorig:RightHandMiddle2 -3.6093 -0.1669 0.0778
                    mixamorig:RightHandMiddle3 -3.4004 -0.6273 0.1148
                      * -3.6205 -0.6492 0.1199
                mixamorig:RightHandThumb1 -3.3269 -2.0474 3.579
                  mixamorig:RightHandThumb2 -3.489 -1.4805 2.8548
                    mixamorig:RightHandThumb3 -3.4086 -1.7658 2.1133
                      * -2.7231 -1.1596 1.7903
                mixamorig:RightHandIndex1 -11.9722 -1.1059 3.7324
                  mixamorig:RightHandIndex2 -3.8387 -0.6406 -0.031
                    mixamorig:RightHandIndex3 -3.3346 -0.7373 -0.0133
                      * -2.9715 -0.8029 0.0009
                mixamorig:RightHandRing1 -12.1659 -1.6803 -1.2769
                  mixamorig:RightHandRing2 -3.5925 -0.2366 -0.0771
                    mixamorig:RightHandRing3 -3.2906 -0.3265 -0.0615
                      * -3.5423 -0.921 -0.02
                mixamorig:RightHandPinky1 -11.0508 -2.187 -3.804
                  mixamorig:RightHandPinky2 -4.1236 -0.3046 0.1212
                    mixamorig:RightHandPinky3 -2.5805 -0.2597 0.0823
                      * -2.9027 -0.3379 0.0963
  mixamorig:RightUpLeg -9.1245 -6.6564 -0.0554
    mixamorig:RightLeg 0 -40.561 -1.7662
      mixamorig:RightFoot 0.4978 -41.9625 -3.3512
        mixamorig:RightToeBase -0.3734 -10.4922 12.6406
          * 0 0 9.9925
  mixamorig:LeftUpLeg 9.1245 -6.6564 -0.0554
    mixamorig:LeftLeg 0 -40.561 -1.7662
      mixamorig:LeftFoot -0.4978 -41.9625 -3.3512
        mixamorig:LeftToeBase 0.3734 -10.4922 12.6406
          * 0 0 9.9925
"""

# Canonical names (features.md section 1) as joint names: each canonical
# joint is a joint of the rig, the toes, headtop and fingers ending in
# zero-length End Sites (cm, own offsets).
RIGS["canonical"] = """
root 0 95 0
  lhip 9 -3 0
    lknee 0 -42 1
      lankle 0 -42 -3
        ltoes 0 -8 16
          * 0 0 0
  rhip -9 -3 0
    rknee 0 -42 1
      rankle 0 -42 -3
        rtoes 0 -8 16
          * 0 0 0
  belly 0 12 0
    chest 0 14 -1
      neck 0 21 -1
        head 0 9 2
          headtop 0 19 0
            * 0 0 0
        lshoulder 17 -2 0
          lelbow 28 0 0
            lwrist 26 0 0
              lfingers 9 0 0
                * 0 0 0
        rshoulder -17 -2 0
          relbow -28 0 0
            rwrist -26 0 0
              rfingers -9 0 0
                * 0 0 0
"""

# 3ds Max Biped names as 3ds Max writes them, with spaces ("Bip01 L Thigh");
# the hierarchy of biped_truebones.

# MakeHuman's default rig (MakeHuman 1.x, MPFB): the bone heads of
# makehumancommunity/mpfb2's src/mpfb/data/rigs/standard/rig.default.json
# (CC0), in its Blender frame (metres, Z up, -Y forward), each with its
# parent; a joint is written at its bone's head and a leaf bone's tail
# becomes its End Site, as MakeHuman's BVH export does. Cut: the face, the
# breasts, all toes but the middle one and all fingers but the middle one's
# first phalanx. Only the L side is listed; R mirrors X.
MH_HEADS = [
    # (bone, parent, head, tail of a leaf bone or None)
    ("root", None, (0.0, 0.06477330, 0.05175670), None),
    ("spine05", "root", (0.0, -0.01320420, 0.05597670), None),
    ("spine04", "spine05", (0.0, 0.02552920, 0.13574751), None),
    ("spine03", "spine04", (0.0, 0.01011170, 0.20200670), None),
    ("spine02", "spine03", (0.0, 0.00838000, 0.27706081), None),
    ("spine01", "spine02", (0.0, 0.01870000, 0.42098001), None),
    ("neck01", "spine01", (0.0, -0.00511330, 0.59595841), None),
    ("neck02", "neck01", (0.0, -0.01649640, 0.62717283), None),
    ("neck03", "neck02", (0.0, -0.02714080, 0.66412342), None),
    ("head", "neck03", (0.0, -0.04428750, 0.69682831), (0.0, -0.03735327, 0.84481418)),
    ("clavicle.L", "spine01", (0.02273620, -0.02162080, 0.52480167), None),
    ("shoulder01.L", "clavicle.L", (0.09904960, -0.02166580, 0.54088461), None),
    ("upperarm01.L", "shoulder01.L", (0.17003959, -0.01931120, 0.50213420), None),
    ("upperarm02.L", "upperarm01.L", (0.21700120, -0.01767500, 0.44795540), None),
    ("lowerarm01.L", "upperarm02.L", (0.33135080, -0.02012620, 0.32153961), None),
    ("lowerarm02.L", "lowerarm01.L", (0.39233360, -0.10171560, 0.25942501), None),
    ("wrist.L", "lowerarm02.L", (0.45331621, -0.18330500, 0.19731040), None),
    ("metacarpal2.L", "wrist.L", (0.46402749, -0.20937040, 0.18163960), None),
    ("finger3-1.L", "metacarpal2.L", (0.49735081, -0.25984541, 0.14583381), (0.50455743, -0.28029749, 0.11987123)),
    ("pelvis.L", "root", (0.0, -0.01320420, 0.05597670), None),
    ("upperleg01.L", "pelvis.L", (0.10138170, -0.00493040, 0.04789000), None),
    ("upperleg02.L", "upperleg01.L", (0.10244670, -0.02968500, -0.03020000), None),
    ("lowerleg01.L", "upperleg02.L", (0.14248370, -0.03737920, -0.34305960), None),
    ("lowerleg02.L", "lowerleg01.L", (0.16153310, -0.03002940, -0.54583579), None),
    ("foot.L", "lowerleg02.L", (0.18058249, -0.02267960, -0.74861199), None),
    ("toe3-1.L", "foot.L", (0.19454120, -0.15346751, -0.79322720), None),
    ("toe3-2.L", "toe3-1.L", (0.19615290, -0.17156459, -0.79570419), None),
    ("toe3-3.L", "toe3-2.L", (0.19648001, -0.18358290, -0.80011880), (0.19615960, -0.19630040, -0.80445421)),
]

# MHX names (MakeHuman eXchange, as issue 11 lists them: root, thigh.L,
# shin.L, foot.L, toe.L, upper_arm.L, forearm.L, hand.L) on joints of the
# MakeHuman default rig above: our reconstruction, not an MHX file. root is
# the pelvis (spine05's head); toe.L ends at the middle toe's tip.
MHX_NAMES = {
    "spine05": "root", "spine04": "spine", "spine03": "spine-1", "spine02": "chest", "spine01": "chest-1",
    "neck01": "neck", "neck02": "neck-1", "head": "head", "clavicle.L": "clavicle.L",
    "upperarm01.L": "upper_arm.L", "lowerarm01.L": "forearm.L", "wrist.L": "hand.L",
    "finger3-1.L": "f_middle.01.L", "pelvis.L": "pelvis.L", "upperleg01.L": "thigh.L",
    "lowerleg01.L": "shin.L", "foot.L": "foot.L", "toe3-1.L": "toe.L",
}


def renamed(bones, names, tails):
    """The bones `names` keeps, renamed; a dropped bone's children hang from
    its nearest kept ancestor; `tails` gives new End Sites by new name."""
    info = {b: (p, h, t) for b, p, h, t in bones}
    out = []
    for b, p, h, t in bones:
        if b not in names:
            continue
        while p is not None and p not in names:
            p = info[p][0]
        n = names[b]
        out.append((n, names.get(p), h, tails.get(n, t)))
    return out


def from_heads(bones, scale=100.0, ground=0.8045):
    """A spec from (bone, parent, head, tail) in a Z-up, -Y-forward frame
    (the L side and the middle; an .L bone gets its .R mirror): BVH
    (x, y, z) = (x, z, -y) * scale; the root's OFFSET puts the height
    `ground` below the heads' origin at y = 0."""
    full = []
    for b, parent, head, tail in bones:
        full.append((b, parent, head, tail))
        if b.endswith(".L"):
            m = lambda v: None if v is None else (-v[0], v[1], v[2])
            rp = parent[:-2] + ".R" if parent and parent.endswith(".L") else parent
            full.append((b[:-2] + ".R", rp, m(head), m(tail)))
    heads = {b: h for b, _, h, _ in full}
    info = {b: (p, h, t) for b, p, h, t in full}
    children = {}
    for b, p, _, _ in full:
        children.setdefault(p, []).append(b)
    conv = lambda d: (d[0] * scale, d[2] * scale, -d[1] * scale)
    num = lambda v: "0" if abs(v) < 5e-5 else "%.4f" % v
    lines = []

    def walk(b, d):
        p, h, t = info[b]
        if p is None:
            off = (h[0] * scale, (h[2] + ground) * scale, -h[1] * scale)
        else:
            ph = heads[p]
            off = conv((h[0] - ph[0], h[1] - ph[1], h[2] - ph[2]))
        lines.append("  " * d + b + " " + " ".join(num(v) for v in off))
        kids = children.get(b, [])
        for c in kids:
            walk(c, d + 1)
        if not kids:
            tt = t if t is not None else h
            lines.append("  " * (d + 1) + "* " + " ".join(num(v) for v in conv((tt[0] - h[0], tt[1] - h[1], tt[2] - h[2]))))

    for r in children[None]:
        walk(r, 0)
    return "\n" + "\n".join(lines) + "\n"


RIGS["makehuman_default"] = from_heads(MH_HEADS)
# The legs hang from the pelvis (MHX root), not from MakeHuman's root bone.
MHX_BONES = [(b, "spine05" if p == "root" and b != "spine05" else p, h, t) for b, p, h, t in MH_HEADS]
RIGS["mhx_names"] = from_heads(renamed(MHX_BONES, MHX_NAMES, {"toe.L": MH_HEADS[-1][3]}))

# A rig whose head sits straight on the spine (no neck joint) and whose
# feet have no toes and a zero-length End Site: Biovision names.
RIGS["no_neck_no_toes"] = """
Hips 0 95.0 0
  Chest 0 30.8 0
    Head 0 30.0 0
      * 0 15.9 0
    LeftCollar 0 23.1 0
      LeftShoulder 18.7 0 0
        LeftElbow 25.3 0 0
          LeftWrist 27.1 0 0
            * 0 0 0
    RightCollar 0 23.1 0
      RightShoulder -18.7 0 0
        RightElbow -25.3 0 0
          RightWrist -27.1 0 0
            * 0 0 0
  LeftHip 11.2 0 0
    LeftKnee 0 -43.9 0
      LeftAnkle 0 -44.5 0
        * 0 0 0
  RightHip -11.2 0 0
    RightKnee 0 -43.9 0
      RightAnkle 0 -44.5 0
        * 0 0 0
"""

# Partial bodies: a hand alone (MakeHuman hand, cut to two fingers), an
# upper body without legs, a test rig of three axes.
RIGS["partial_hand"] = """
lHand 0 0 0
  metacarpal1.l 2.81567 -0.27918 0.53166
    finger2-1.l 6.29293 0.27239 2.52009
      finger2-2.l 2.31053 -0.32052 -0.06051
        finger2-3.l 2.05103 -0.2954 -0.16488
          * 2.376823 -0.681367 -0.183876
  metacarpal2.l 2.81567 -0.27918 0.53166
    finger3-1.l 6.31364 0.62612 0.31853
      finger3-2.l 3.01573 -0.58947 -0.08854
        finger3-3.l 2.48212 -0.42627 0.07667
          * 2.34417 -0.731978 0.00326
"""

RIGS["partial_upper_body"] = """
Hips 0 100.0 0
  Spine 0 10.0 0
    Spine1 0 10.0 0
      Spine2 0 10.0 0
        Neck 0 15.0 0
          Head 0 9.0 0
            * 0 17.0 0
        LeftShoulder 3.0 10.0 0
          LeftArm 13.0 0 0
            LeftForeArm 27.0 0 0
              LeftHand 26.0 0 0
                * 9.0 0 0
        RightShoulder -3.0 10.0 0
          RightArm -13.0 0 0
            RightForeArm -27.0 0 0
              RightHand -26.0 0 0
                * -9.0 0 0
"""

# A full body whose joint names no rule knows (a studio's own naming): refused
# as it is, loaded with custom_names.mapping.json (own work, cm).
RIGS["custom_names"] = """
jnt_pelvis 0 95 0
  jnt_spineA 0 12 0
    jnt_spineB 0 14 -1
      jnt_neckBase 0 21 -1
        jnt_skull 0 9 2
          * 0 19 0
        jnt_L_clav 3 -1 0
          jnt_L_humerus 14 -1 0
            jnt_L_radius 28 0 0
              jnt_L_carpus 26 0 0
                * 9 0 0
        jnt_R_clav -3 -1 0
          jnt_R_humerus -14 -1 0
            jnt_R_radius -28 0 0
              jnt_R_carpus -26 0 0
                * -9 0 0
  jnt_L_femur 9 -3 0
    jnt_L_tibia 0 -42 1
      jnt_L_tarsus 0 -42 -3
        * 0 -8 16
  jnt_R_femur -9 -3 0
    jnt_R_tibia 0 -42 1
      jnt_R_tarsus 0 -42 -3
        * 0 -8 16
"""

RIGS["partial_axes"] = """
Origin 0 0 0
  AxisX 10 0 0
    * 1 0 0
  AxisY 0 10 0
    * 0 1 0
  AxisZ 0 0 10
    * 0 0 1
"""


def parse(spec):
    nodes = []  # (depth, name, offset)
    for line in spec.strip("\n").split("\n"):
        if not line.strip():
            continue
        depth = (len(line) - len(line.lstrip(" "))) // 2
        parts = line.strip().split(" ")
        name = " ".join(parts[:-3])
        off = [float(v) for v in parts[-3:]]
        nodes.append((depth, name, off))
    return nodes


def fmt(v):
    s = f"{v:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


ROOT_CHANNELS = "Xposition Yposition Zposition Zrotation Xrotation Yrotation"
JOINT_CHANNELS = "Zrotation Xrotation Yrotation"

# Channel lists of rigs that keep their source's: root and other joints,
# and the root's position on every frame when its OFFSET is not it.
OPTS = {
    "axis_neuron": {
        "root": "Xposition Yposition Zposition Yrotation Xrotation Zrotation",
        "joint": "Xposition Yposition Zposition Yrotation Xrotation Zrotation",
    },
    "mixamo": {
        "root": "Xposition Yposition Zposition Zrotation Yrotation Xrotation",
        "joint": "Zrotation Yrotation Xrotation",
        "root_pos": (0.0, 98.29, 0.0),
    },
}


def write(name, spec):
    opts = OPTS.get(name, {})
    root_ch = opts.get("root", ROOT_CHANNELS).split()
    joint_ch = opts.get("joint", JOINT_CHANNELS).split()
    nodes = parse(spec)
    out = ["HIERARCHY"]
    stack = []
    joints = []
    for i, (depth, jname, off) in enumerate(nodes):
        while stack and stack[-1] >= depth:
            d = stack.pop()
            out.append("  " * d + "}")
        ind = "  " * depth
        if jname == "*":
            out.append(ind + "End Site")
            out.append(ind + "{")
            out.append(ind + "  OFFSET " + " ".join(fmt(v) for v in off))
        else:
            ch = root_ch if i == 0 else joint_ch
            out.append(ind + ("ROOT " if i == 0 else "JOINT ") + jname)
            out.append(ind + "{")
            out.append(ind + "  OFFSET " + " ".join(fmt(v) for v in off))
            out.append(ind + "  CHANNELS %d %s" % (len(ch), " ".join(ch)))
            joints.append((i, jname, off))
        stack.append(depth)
    while stack:
        d = stack.pop()
        out.append("  " * d + "}")
    out.append("MOTION")
    out.append(f"Frames: {FRAMES}")
    out.append(f"Frame Time: {FRAME_TIME:.6f}")
    # Scale of the rig, for the root's walk.
    scale = max(abs(v) for (_, _, o) in joints for v in o) or 1.0
    axis = {"X": 0, "Y": 1, "Z": 2}
    for f in range(FRAMES):
        t = f * FRAME_TIME
        row = []
        for k, (i, jname, off) in enumerate(joints):
            if i == 0:
                p = opts.get("root_pos", off)
                pos = [p[0], p[1] + 0.01 * scale * math.sin(2 * math.pi * t), p[2] + 0.05 * scale * t]
            else:
                pos = off
            amp = 6.0 if i == 0 else 12.0
            c = 0
            for chan in root_ch if i == 0 else joint_ch:
                if chan.endswith("position"):
                    row.append(pos[axis[chan[0]]])
                    continue
                # Zero on frame 1 (the rest pose), a different sway per joint.
                w = 0.5 + 0.5 * math.sin(0.9 * k + 1.7 * c)
                row.append(amp * w * math.sin(2 * math.pi * (0.7 + 0.13 * c) * t))
                c += 1
        out.append(" ".join(fmt(v) for v in row))
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), name + ".bvh")
    with open(path, "w") as fh:
        fh.write("\n".join(out) + "\n")


if __name__ == "__main__":
    for n, s in RIGS.items():
        write(n, s)
