"""Shape aliases used across trijax (jaxtyping notation, documentation only).

`N` is the number of quadrature nodes or time samples, `H` the number of harmonics per side,
`...` any leading batch axes.
"""

from jaxtyping import Array, ArrayLike, Bool, Float

Scalar = Float[Array, ""]
ScalarLike = Float[ArrayLike, ""]
Sides = Float[Array, "... 3"]  # (k, l, m), always in this order
Coefficients = Float[Array, "... 3 H"]
Positions = Float[Array, "... 3 2"]  # sphere centres, sphere index first
Twist = Float[Array, "... 3"]  # (V_x, V_y, Omega) in the body frame
Motion = Float[Array, "... 3"]  # (dX, dY, dtheta) rigid motion in the starting frame

__all__ = [
    "Array",
    "ArrayLike",
    "Bool",
    "Coefficients",
    "Float",
    "Motion",
    "Positions",
    "Scalar",
    "ScalarLike",
    "Sides",
    "Twist",
]
