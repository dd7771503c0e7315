//! Parametric human hand: 22 CyberGlove joint angles, joint limits, individual shapes, key postures and forward kinematics.
#![deny(missing_docs)]
