"""Plants as compiled kernels: axis, vertical, rotary stand, full attitude + vertical."""
