#!/usr/bin/env python3
"""Writes the BVH files of the rigs corpus (tests/rigs/*.bvh).

Each rig below is the HIERARCHY of a real file or of a family's published
naming (see manifest.json for where each comes from and under what licence);
the MOTION is generated here (frame 1 is the rest pose, then small
deterministic rotations about it and a slow walk of the root), so that no third-party motion is committed.

Spec lines: two spaces of indent per level, then `name x y z` (the OFFSET);
`*` is an End Site. The root gets 6 channels, every other joint 3.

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

# smpl2bvh: SMPL's 24 joints with its names and parents; offsets of the
# neutral SMPL body (metres, rounded).
RIGS["smpl_smpl2bvh"] = """
pelvis 0 0.92 0
  left_hip 0.0696 -0.0914 -0.0068
    left_knee 0.0343 -0.3752 -0.0045
      left_ankle -0.0136 -0.398 -0.0437
        left_foot 0.0264 -0.0558 0.1193
          * 0 0 0
  right_hip -0.0677 -0.0905 -0.0043
    right_knee -0.0383 -0.3826 -0.0089
      right_ankle 0.0158 -0.3984 -0.0423
        right_foot -0.0254 -0.0481 0.1233
          * 0 0 0
  spine1 -0.0025 0.109 -0.0267
    spine2 0.0055 0.1352 0.0011
      spine3 0.0015 0.0529 0.0254
        neck -0.0028 0.2139 -0.0429
          head 0.0052 0.065 0.0513
            * 0 0 0
        left_collar 0.0788 0.1217 -0.0341
          left_shoulder 0.091 0.0305 -0.0089
            left_elbow 0.2596 -0.0128 -0.0275
              left_wrist 0.2492 0.009 -0.0012
                left_palm 0.084 -0.0082 -0.0149
                  * 0 0 0
        right_collar -0.0818 0.1188 -0.0386
          right_shoulder -0.096 0.0326 -0.0091
            right_elbow -0.2537 -0.0133 -0.0214
              right_wrist -0.2553 0.0078 -0.0056
                right_palm -0.0847 -0.0061 -0.0103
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

# Rokoko Studio's Newton skeleton names (Spine1..Spine4, LeftThigh/LeftShin,
# LeftToe and LeftToeEnd), cm.
RIGS["rokoko_newton"] = """
Hips 0 98.0 0
  LeftThigh 9.0 -5.0 0
    LeftShin 0 -44.0 0
      LeftFoot 0 -42.0 0
        LeftToe 0 -7.0 13.0
          LeftToeEnd 0 0 6.0
            * 0 0 0
  RightThigh -9.0 -5.0 0
    RightShin 0 -44.0 0
      RightFoot 0 -42.0 0
        RightToe 0 -7.0 13.0
          RightToeEnd 0 0 6.0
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

# Perception Neuron (Axis Neuron) names: Spine..Spine3, the feet ending in a
# zero-length End Site, hands with InHand joints (cut to the middle finger).
RIGS["axis_neuron"] = """
Hips 0 96.0 0
  RightUpLeg -9.5 0 0
    RightLeg 0 -43.0 0
      RightFoot 0 -42.0 0
        * 0 0 0
  LeftUpLeg 9.5 0 0
    LeftLeg 0 -43.0 0
      LeftFoot 0 -42.0 0
        * 0 0 0
  Spine 0 10.0 0
    Spine1 0 9.0 0
      Spine2 0 9.0 0
        Spine3 0 9.0 0
          Neck 0 14.0 0
            Head 0 9.0 0
              * 0 17.0 0
          RightShoulder -3.5 10.0 0
            RightArm -14.0 0 0
              RightForeArm -28.0 0 0
                RightHand -26.0 0 0
                  RightInHandMiddle -3.5 0 0
                    RightHandMiddle1 -5.5 0 0
                      RightHandMiddle2 -4.0 0 0
                        * -2.5 0 0
          LeftShoulder 3.5 10.0 0
            LeftArm 14.0 0 0
              LeftForeArm 28.0 0 0
                LeftHand 26.0 0 0
                  LeftInHandMiddle 3.5 0 0
                    LeftHandMiddle1 5.5 0 0
                      LeftHandMiddle2 4.0 0 0
                        * 2.5 0 0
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

RIGS["mixamo"] = """
mixamorig:Hips 0 104.0 0
  mixamorig:Spine 0 9.9 -0.9
    mixamorig:Spine1 0 11.6 0
      mixamorig:Spine2 0 13.3 0
        mixamorig:Neck 0 14.9 0
          mixamorig:Head 0 9.4 3.2
            mixamorig:HeadTop_End 0 17.6 6.0
              * 0 0 0
        mixamorig:LeftShoulder 6.1 9.1 0
          mixamorig:LeftArm 12.9 0 0
            mixamorig:LeftForeArm 27.4 0 0
              mixamorig:LeftHand 27.7 0 0
                mixamorig:LeftHandMiddle1 9.5 0 0
                  * 3.5 0 0
        mixamorig:RightShoulder -6.1 9.1 0
          mixamorig:RightArm -12.9 0 0
            mixamorig:RightForeArm -27.4 0 0
              mixamorig:RightHand -27.7 0 0
                mixamorig:RightHandMiddle1 -9.5 0 0
                  * -3.5 0 0
  mixamorig:LeftUpLeg 9.1 -6.6 0
    mixamorig:LeftLeg 0 -44.3 0
      mixamorig:LeftFoot 0 -42.1 0
        mixamorig:LeftToeBase 0 -8.0 13.6
          mixamorig:LeftToe_End 0 0 8.2
            * 0 0 0
  mixamorig:RightUpLeg -9.1 -6.6 0
    mixamorig:RightLeg 0 -44.3 0
      mixamorig:RightFoot 0 -42.1 0
        mixamorig:RightToeBase 0 -8.0 13.6
          mixamorig:RightToe_End 0 0 8.2
            * 0 0 0
"""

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


def write(name, spec):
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
            out.append(ind + ("ROOT " if i == 0 else "JOINT ") + jname)
            out.append(ind + "{")
            out.append(ind + "  OFFSET " + " ".join(fmt(v) for v in off))
            if i == 0:
                out.append(ind + "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
            else:
                out.append(ind + "  CHANNELS 3 Zrotation Xrotation Yrotation")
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
    for f in range(FRAMES):
        t = f * FRAME_TIME
        row = []
        for k, (i, jname, off) in enumerate(joints):
            if i == 0:
                row += [off[0], off[1] + 0.01 * scale * math.sin(2 * math.pi * t), off[2] + 0.05 * scale * t]
            amp = 6.0 if i == 0 else 12.0
            for c in range(3):
                # Zero on frame 1 (the rest pose), a different sway per joint.
                w = 0.5 + 0.5 * math.sin(0.9 * k + 1.7 * c)
                row.append(amp * w * math.sin(2 * math.pi * (0.7 + 0.13 * c) * t))
        out.append(" ".join(fmt(v) for v in row))
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), name + ".bvh")
    with open(path, "w") as fh:
        fh.write("\n".join(out) + "\n")


if __name__ == "__main__":
    for n, s in RIGS.items():
        write(n, s)
