"""Batched entry points split over several devices (`trijax._core._sharding`).

Four CPU devices need `XLA_FLAGS=--xla_force_host_platform_device_count=4` before JAX
starts, so the sharded side runs in a subprocess; this process (one device) computes the
unsharded reference.
"""

import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np

import trijax as tj

from helpers import random_gait

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

def _gaits(n, seed=11):
    rng = np.random.default_rng(seed)
    return tj.stack_gaits([random_gait(rng, harmonics=2, amplitude=0.15) for _ in range(n)])


SHARDED = textwrap.dedent(
    """
    import json, sys
    import jax, jax.numpy as jnp, numpy as np
    import trijax as tj
    data = np.load(sys.argv[1])
    gaits = tj.Gait(data["mean"], data["cos"], data["sin"])  # 12 gaits
    robot = tj.Robot(0.1, "rpy")
    ten = jax.tree_util.tree_map(lambda x: x[:10], gaits)
    placed, count = tj.shard_gaits(gaits)
    net = tj.net_motion(placed, robot)
    summary = tj.period_summary(placed, robot)
    grad = jax.jit(jax.grad(lambda c: jnp.sum(tj.net_motion(tj.Gait(ten.mean, c, ten.sin), robot)[:, 0])))(ten.cos)
    swept = tj.sweep(tj.summary_fields("net", "mean_power"), ten, robot, sys.argv[3], chunk=4,
                     progress=False)
    # An invalid gait under `jit`: every device raises (the process must not hang in a
    # collective waiting for the device whose check failed, nor abort).
    bad = tj.Gait(ten.mean, ten.cos.at[7, 0, 0].set(0.9), ten.sin)
    caught = {}
    for name, run in (
            ("net_motion", lambda: jax.jit(lambda g: tj.net_motion(g, robot))(bad)),
            ("gradient", lambda: jax.jit(jax.grad(lambda c: jnp.sum(tj.net_motion(tj.Gait(bad.mean, c, bad.sin),
                                                                                 robot))))(bad.cos)),
            ("simulate", lambda: jax.jit(lambda g: tj.simulate_batch(g, robot, samples_per_period=16).centroid)(bad))):
        try:
            jax.block_until_ready(run())
            caught[name] = None
        except jax.errors.JaxRuntimeError as e:
            caught[name] = str(e)
    np.savez(sys.argv[2], net10=np.asarray(tj.net_motion(ten, robot)), net12=np.asarray(net),
             power=np.asarray(summary.mean_power), grad=np.asarray(grad),
             sweep_net=swept["net"], sweep_power=swept["mean_power"],
             error=np.asarray(tj.net_motion_and_error(ten, robot)[1]))
    print(json.dumps(dict(
        devices=len(jax.devices()), count=count,
        input_shards=[list(s.data.shape) for s in placed.cos.addressable_shards],
        output_shards=[list(s.data.shape) for s in net.addressable_shards],
        output_devices=sorted(str(s.device) for s in net.addressable_shards),
        spec=str(net.sharding.spec), summary_spec=str(summary.mean_power.sharding.spec),
        jaxpr_has_shard_map="shard_map" in str(jax.make_jaxpr(lambda g: tj.net_motion(g, robot))(ten)),
        caught=caught,
    )))
    """
)


def test_sharded_equals_unsharded_and_is_split(tmp_path):
    gaits = _gaits(12)
    np.savez(tmp_path / "gaits.npz", mean=gaits.mean, cos=gaits.cos, sin=gaits.sin)
    env = dict(os.environ, XLA_FLAGS=os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4",
               JAX_PLATFORMS="cpu", PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-c", SHARDED, str(tmp_path / "gaits.npz"), str(tmp_path / "out.npz"),
         str(tmp_path / "sweep")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        # The unsharded reference (this process has one device), computed while the sharded
        # run compiles on the other core.
        assert len(jax.devices()) == 1
        robot = tj.Robot(0.1, "rpy")
        ten = jax.tree_util.tree_map(lambda x: x[:10], gaits)
        net = np.asarray(tj.net_motion(gaits, robot))
        summary = tj.period_summary(gaits, robot)
        power = np.asarray(summary.mean_power)
        error = np.asarray(summary.error)[:10]  # per gait: the error estimate of `ten`
        grad = jax.jit(jax.grad(lambda c: jnp.sum(tj.net_motion(tj.Gait(ten.mean, c, ten.sin), robot)[:, 0])))(ten.cos)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr[-3000:]
    info = json.loads(stdout.strip().splitlines()[-1])
    out = np.load(tmp_path / "out.npz")
    # The work is split: 4 devices, 3 gaits each, for the input and the result.
    assert info["devices"] == 4 and info["count"] == 12
    assert info["input_shards"] == [[3, 3, 2]] * 4
    assert info["output_shards"] == [[3, 3]] * 4
    assert len(set(info["output_devices"])) == 4
    assert info["spec"] == info["summary_spec"] == str(jax.sharding.PartitionSpec("gaits"))
    assert info["jaxpr_has_shard_map"]
    # ... and gives the unsharded numbers.
    np.testing.assert_allclose(out["net12"], net, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(out["net10"], net[:10], rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(out["sweep_net"], net[:10], rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(out["power"], power, rtol=1e-13)
    np.testing.assert_allclose(out["sweep_power"], power[:10], rtol=1e-13)
    np.testing.assert_allclose(out["error"], error, rtol=1e-9, atol=1e-16)
    np.testing.assert_allclose(out["grad"], grad, rtol=1e-12, atol=1e-16)
    # An invalid row raises under `jit` on four devices, naming the row, the side and the time.
    for name, text in info["caught"].items():
        assert text is not None, f"{name}: no error for an invalid gait on 4 devices"
        assert "gait[7]: spheres overlap: side k (spheres 1-3)" in text and "at tau = " in text, (name, text[-500:])
    assert "for simulate" in info["caught"]["simulate"]
    # Gathering the diagnosis to one device for its check was the partitioner's fallback.
    assert "Involuntary full rematerialization" not in stderr


def test_one_device_costs_nothing():
    # With one device the program is the unsharded one: no shard_map, no padding.
    gaits = _gaits(5, seed=3)
    robot = tj.Robot(0.1, "rpy")
    jaxpr = str(jax.make_jaxpr(lambda g: tj.net_motion(g, robot))(gaits))
    assert "shard_map" not in jaxpr
    placed, count = tj.shard_gaits(tj.stack_gaits([gaits, gaits]))
    assert count == 10 and placed.mean.shape == (10, 3)
    assert len(tj.batch_mesh().devices.ravel()) == 1


def test_chunks_of_rows_keep_the_order_and_drop_the_padding():
    # `in_chunks(rows=...)`: a function of a whole chunk (here one that mixes its rows: each
    # row minus the chunk's first) over 7 rows, 3 at most per chunk (three chunks of 3, the
    # last padded with copies of row 6), against the chunks written out with numpy.
    from trijax._core._sharding import in_chunks

    x = np.arange(14.0).reshape(7, 2) ** 2
    out = np.asarray(in_chunks(None, jnp.asarray(x), 3, rows=lambda c: c - c[:1]))
    padded = np.concatenate([x, x[-1:], x[-1:]])
    expected = np.concatenate([c - c[:1] for c in padded.reshape(3, 3, 2)])[:7]
    np.testing.assert_array_equal(out, expected)
    one = np.asarray(in_chunks(None, jnp.asarray(x), 8, rows=lambda c: c - c[:1]))  # one chunk, no loop
    np.testing.assert_array_equal(one, x - x[:1])
