"""Fusion with visual odometry (DESIGN §6): the Kalman filter, a flight and its VO, the correctors, the fusion loop, Table II."""
