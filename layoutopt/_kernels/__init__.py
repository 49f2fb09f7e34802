"""Numba helpers below every stage, shared by the kernels of several stages."""
