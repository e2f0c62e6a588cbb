"""Float64 policy.

trijax switches JAX's `jax_enable_x64` flag on when it is imported: the physics is only
meaningful in float64 (the per-period map is accurate to 1e-9 and its gradients are checked
against finite differences). Because a user could switch the flag off again afterwards, every
public constructor calls `require_float64`, which raises instead of computing in float32.
"""

import jax
import jax.numpy as jnp


def enable_float64() -> None:
    jax.config.update("jax_enable_x64", True)


def require_float64() -> None:
    if not jax.config.read("jax_enable_x64"):
        raise RuntimeError(
            "trijax needs float64 but jax_enable_x64 has been switched off after trijax was "
            "imported; call jax.config.update('jax_enable_x64', True)"
        )


def as_float64(x, name: str) -> jax.Array:
    """Convert to a float64 array; a complex, string or object input is a `ValueError`."""
    require_float64()
    if isinstance(x, jax.core.Tracer):
        if not jnp.issubdtype(x.dtype, jnp.floating) and not jnp.issubdtype(x.dtype, jnp.integer):
            raise ValueError(f"{name} must be real, got dtype {x.dtype}")
        return x.astype(jnp.float64)
    try:
        arr = jnp.asarray(x)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a real array, got {type(x).__name__}: {e}") from None
    if not (jnp.issubdtype(arr.dtype, jnp.floating) or jnp.issubdtype(arr.dtype, jnp.integer)):
        raise ValueError(f"{name} must be real, got dtype {arr.dtype}")
    return arr.astype(jnp.float64)
