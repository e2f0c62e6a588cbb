"""Float64 policy.

trijax switches JAX's `jax_enable_x64` flag on when it is imported: the physics is only
meaningful in float64 (the per-period map is accurate to 1e-9 and its gradients are checked
against finite differences). Because a user could switch the flag off again afterwards, every
public constructor calls `require_float64`, which raises instead of computing in float32.

Host data becomes float64 device arrays here (`as_float64`, `to_device`), and small glue
between compiled kernels runs on the host where its operand is concrete (`on_host`,
`stack_on_host`): eagerly, JAX compiles a program for each operation and shape.
"""

import jax
import jax.numpy as jnp
import numpy as np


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
    if isinstance(x, jax.Array):
        if not (jnp.issubdtype(x.dtype, jnp.floating) or jnp.issubdtype(x.dtype, jnp.integer)):
            raise ValueError(f"{name} must be real, got dtype {x.dtype}")
        return x if x.dtype == jnp.float64 and not x.weak_type else x.astype(jnp.float64)
    # Host data is converted on the host and placed as it is: `jnp.asarray` of a numpy
    # array compiles a small program for each new shape (in the JAX this was written for).
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError):  # a sequence holding tracers, say: JAX's own conversion
        try:
            arr = jnp.asarray(x)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{name} must be a real array, got {type(x).__name__}: {e}") from None
        return as_float64(arr, name)
    if arr.dtype == object:
        raise ValueError(f"{name} must be a real array, got {type(x).__name__}")
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"{name} must be real, got dtype {arr.dtype}")
    return to_device(np.array(arr, dtype=np.float64), fresh=True)  # a copy: see `to_device`


def to_device(x, *, fresh: bool = False) -> jax.Array:
    """A host array on the default device, unchanged, without compiling anything
    (`jax.device_put`; `jnp.asarray` compiles a small program per shape). The result owns
    its data: `device_put` may keep an aligned host buffer as it is, which its owner could
    then write to, so `x` is copied first unless `fresh` (made here, or a view of a JAX
    array's own buffer, which nothing writes to)."""
    x = np.asarray(x)
    return jax.device_put(x if fresh else x.copy())


def xp_of(a):
    """numpy for a host array (inside `on_host`), jax.numpy otherwise."""
    return np if isinstance(a, np.ndarray) else jnp


def on_host(fn, x):
    """`fn(x)` for a small reshaping or indexing `fn` (written for numpy and jax arrays
    alike), on the host for a concrete array and placed back on its device: eagerly, JAX
    compiles a program for each such operation and shape. A traced `x`, and an array
    spread over several devices, get `fn(x)` as it is."""
    if isinstance(x, jax.core.Tracer):
        return fn(x)
    if isinstance(x, jax.Array):
        if len(x.sharding.device_set) != 1:
            return fn(x)
        return _placed_like(np.asarray(fn(np.asarray(x))), [x])
    return to_device(fn(np.asarray(x)))


def _placed_like(y: np.ndarray, xs) -> jax.Array:
    """`y` (made from JAX arrays' buffers or new: `to_device`'s `fresh`) on the one device
    of the arrays `xs`, committed to it where one of them is (as the result of a JAX
    operation on them would be: jit keys its programs on it)."""
    committed = [x for x in xs if isinstance(x, jax.Array) and x.committed]
    if not committed:
        return to_device(y, fresh=True)
    return jax.device_put(y, next(iter(committed[0].sharding.device_set)))


def stack_on_host(xs, axis: int = 0) -> jax.Array:
    """`jnp.stack(xs, axis)`, on the host where every element is concrete and on one device
    (placed there): eagerly, `jnp.stack` compiles a program per count and shape."""
    if any(isinstance(x, jax.core.Tracer) for x in xs):
        return jnp.stack(xs, axis)
    devices = set()
    for x in xs:
        if isinstance(x, jax.Array):
            devices |= x.sharding.device_set
    if len(devices) > 1:
        return jnp.stack(xs, axis)
    return _placed_like(np.stack([np.asarray(x) for x in xs], axis), xs)
