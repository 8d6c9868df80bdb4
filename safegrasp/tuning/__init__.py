"""Robust tuning of the controller gains: the tuner, its smooth CasADi closed loop, scenarios, validation.

Loaded on use (imports CasADi): ``safegrasp.tune``.
"""
