"""The binding's outputs are allocated uninitialized: every element must be
written by the batch kernels (including lanes of unusable input and the tail
of the last chunk), and the benchmark-only scalar loops must agree with the
batch path."""

import numpy as np
import pytest

import gonio

MODELS = [
    {"type": "diffuse", "reflectance": [0.2, 0.5, 0.8]},
    {"type": "roughconductor", "alpha": 0.3, "material": "Au"},
    {"type": "principled", "roughness": 0.4, "spec_trans": 0.3},
]


def _dirs(rng, n):
    v = rng.normal(size=(n, 3)).astype(np.float32)
    v[::7] = np.nan          # unusable input: must give the zero record, not stale memory
    v[3::11] = 0.0
    return v


@pytest.mark.parametrize("d", MODELS, ids=lambda d: d["type"])
def test_every_output_element_is_written(d):
    b = gonio.load(d)
    rng = np.random.default_rng(5)
    for n in (1, 63, 65, 4097, 20011):   # partial chunks, serial and parallel sizes
        wi, wo, u = _dirs(rng, n), _dirs(rng, n), rng.random((n, 3), dtype=np.float32)
        for _ in range(3):
            # Freed NaN-filled blocks of the output sizes, for the allocator to hand back.
            junk = [np.full((n, 3), np.nan, np.float32) for _ in range(4)] + [np.full(n, np.nan, np.float32) for _ in range(4)]
            del junk
            f, p, s = b.eval(wi, wo), b.pdf(wi, wo), b.sample(wo, u)
            for a in (f, p, s.wi, s.weight, s.pdf, s.eta):
                assert np.isfinite(a).all()
            bad = ~np.isfinite(wi).all(1) | ~np.isfinite(wo).all(1) | (np.abs(wi).sum(1) == 0) | (np.abs(wo).sum(1) == 0)
            assert (f[bad] == 0).all() and (p[bad] == 0).all()
            bad_wo = ~np.isfinite(wo).all(1) | (np.abs(wo).sum(1) == 0)
            assert (s.lobe[bad_wo] == 0).all() and (s.pdf[bad_wo] == 0).all() and (s.eta[bad_wo] == 1).all()


@pytest.mark.parametrize("d", MODELS, ids=lambda d: d["type"])
def test_scalar_loops_agree_with_the_batch_path(d):
    b = gonio.load(d)
    rng = np.random.default_rng(9)
    n = 3000
    wi, wo, u = _dirs(rng, n), _dirs(rng, n), rng.random((n, 3), dtype=np.float32)
    f_loop, secs = b._core._eval_scalar_loop(wi, wo)
    assert secs >= 0
    np.testing.assert_allclose(b.eval(wi, wo), f_loop, rtol=2e-4, atol=1e-6)
    s = b.sample(wo, u)
    s_wi, s_w, s_pdf, _ = b._core._sample_scalar_loop(wo, u)
    ok = (s.pdf > 0) & (s_pdf > 0)
    assert ok.mean() > 0.3 and ((s.pdf > 0) == (s_pdf > 0)).mean() > 0.999
    np.testing.assert_allclose(s.wi[ok], s_wi[ok], rtol=1e-4, atol=2e-5)
    np.testing.assert_allclose(s.pdf[ok], s_pdf[ok], rtol=5e-4)
    with pytest.raises(ValueError, match="same number of rows"):
        b._core._eval_scalar_loop(wi, wo[:-1])


def test_copy_bandwidth_is_positive_and_checks_its_arguments():
    assert gonio._core._copy_bandwidth(4, 1, 1) > 0
    with pytest.raises(ValueError, match="positive"):
        gonio._core._copy_bandwidth(0, 1, 1)


def test_every_kernel_variant_gives_the_same_values():
    """GONIO_SIMD caps the instruction set; each variant must agree with the best one.
    The FMA variants round a fused multiply-add once where the portable one rounds
    twice: in a lane that cancels (a sampled normal near the rim of the visible-normal
    disk) that moves a value by up to ~5e-4 relative (1 lane of 5,000 here), so 1 in
    2,000 may be off by up to 1e-2, the rest within 2e-4."""
    import subprocess
    import sys

    script = (
        "import numpy as np, gonio, sys\n"
        "rng = np.random.default_rng(5)\n"
        "v = rng.normal(size=(2, 5000, 3)).astype(np.float32); v[..., 2] = np.abs(v[..., 2])\n"
        "v /= np.linalg.norm(v, axis=-1, keepdims=True)\n"
        "u = rng.random((5000, 3), dtype=np.float32)\n"
        "out = [gonio._core.simd_variant()]\n"
        "for d in [{'type': 'roughconductor', 'distribution': 'ggx', 'alpha_u': 0.1, 'alpha_v': 0.3, 'material': 'Au'},\n"
        "          {'type': 'roughdielectric', 'alpha': 0.2}, {'type': 'principled', 'spec_trans': 0.5, 'clearcoat': 0.5}]:\n"
        "    b = gonio.load(d); s = b.sample(v[1], u)\n"
        "    out += [b.eval(v[0], v[1]).tolist(), b.pdf(v[0], v[1]).tolist(), s.wi.tolist(), s.pdf.tolist()]\n"
        "import json; sys.stdout.write(json.dumps(out))\n"
    )
    import json
    import os

    runs = {}
    for cap in ["portable", "avx2", "avx512"]:
        env = dict(os.environ, GONIO_SIMD=cap)
        res = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
        out = json.loads(res.stdout)
        runs[out[0]] = [np.asarray(x) for x in out[1:]]
    assert "portable" in runs and gonio._core.simd_variant() in runs
    best = runs[gonio._core.simd_variant()]
    for name, got in runs.items():
        for a, b in zip(got, best):
            np.testing.assert_allclose(a, b, rtol=1e-2, atol=1e-6, err_msg=name)
            off = ~np.isclose(a, b, rtol=2e-4, atol=1e-6)
            assert off.mean() <= 1 / 2000, f"{name}: {off.sum()} of {off.size} values differ by more than 2e-4"


def test_large_outputs_reuse_cached_buffers_without_aliasing():
    """Outputs of at least 1 MiB view cached buffers; values match the small-array path and live arrays never share memory."""
    b = gonio.load({"type": "roughconductor", "distribution": "ggx", "alpha_u": 0.1, "alpha_v": 0.3, "material": "Au"})
    rng = np.random.default_rng(12)
    n = 1 << 17  # 1.5 MiB of RGB: pooled; each half alone (768 KiB) is not
    wi, wo, u = _dirs(rng, n), _dirs(rng, n), rng.random((n, 3), dtype=np.float32)
    gonio._core.free_cached_memory()
    f = b.eval(wi, wo)
    assert type(f.base).__name__ == "PooledBuffer" and f.flags.writeable and f.flags.c_contiguous
    halves = np.concatenate([b.eval(wi[: n // 2], wo[: n // 2]), b.eval(wi[n // 2:], wo[n // 2:])])
    assert halves.base is None or type(halves.base).__name__ != "PooledBuffer"
    np.testing.assert_array_equal(f, halves)
    # A second live result gets its own buffer; a freed one is reused, with fresh values.
    g = b.eval(wo, wi)
    assert not np.shares_memory(f, g)
    expect_g = g.copy()
    del f
    cached = gonio._core._cached_bytes()
    assert cached >= n * 12
    h = b.eval(wi, wo)
    np.testing.assert_array_equal(h, halves)
    np.testing.assert_array_equal(g, expect_g)
    s = b.sample(wo, u)
    for a in (s.wi, s.weight, s.pdf, s.lobe, s.eta):
        assert not np.shares_memory(a, h) and not np.shares_memory(a, g)
    ref = [b.sample(wo[: n // 2], u[: n // 2]), b.sample(wo[n // 2:], u[n // 2:])]
    for name in ("wi", "weight", "pdf", "lobe", "eta"):
        np.testing.assert_array_equal(getattr(s, name), np.concatenate([getattr(r, name) for r in ref]), err_msg=name)
    del g, h, s
    assert gonio._core.free_cached_memory() > 0 and gonio._core._cached_bytes() == 0


def test_an_unknown_gonio_simd_value_is_reported_not_fatal():
    import os
    import subprocess
    import sys

    env = dict(os.environ, GONIO_SIMD="avx-2")
    code = "import gonio, numpy as np; b = gonio.load({'type': 'diffuse'}); print(b.eval(np.eye(3, dtype=np.float32), np.eye(3, dtype=np.float32))[2, 0])"
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "GONIO_SIMD" in r.stderr and "avx-2" in r.stderr and "portable, avx2, avx512" in r.stderr
    assert abs(float(r.stdout) - 0.5 / np.pi) < 1e-6


def test_streaming_stores_give_the_same_values():
    """GONIO_STREAMING=always writes large (64-byte aligned, pooled) outputs with
    non-temporal stores; the values must be those of ordinary stores, bit for bit."""
    import os
    import subprocess
    import sys
    script = (
        "import gonio, numpy as np, sys\n"
        "rng = np.random.default_rng(3)\n"
        "n = (1 << 17) + 37\n"
        "v = lambda: rng.normal(size=(n, 3)).astype(np.float32)\n"
        "wi, wo, u = v(), v(), rng.random((n, 3), dtype=np.float32)\n"
        "b = gonio.load({'type': 'principled', 'roughness': 0.4, 'spec_trans': 0.3})\n"
        "s = b.sample(wo, u)\n"
        "f = b.eval(wi, wo)\n"
        "assert type(f.base).__name__ == 'PooledBuffer'\n"
        "sys.stdout.buffer.write(b''.join(a.tobytes() for a in (f, b.pdf(wi, wo), s.wi, s.weight, s.pdf, s.lobe, s.eta)))\n"
    )
    out = {}
    for policy in ("never", "always"):
        env = dict(os.environ, GONIO_STREAMING=policy)
        out[policy] = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, check=True).stdout
    assert len(out["never"]) > 1 << 20 and out["never"] == out["always"]
    r = subprocess.run([sys.executable, "-c", "import gonio, numpy as np; gonio.load({'type': 'diffuse'}).eval(np.ones((3, 3), np.float32), np.ones((3, 3), np.float32))"],
                       env=dict(os.environ, GONIO_STREAMING="sometimes"), capture_output=True, text=True)
    assert r.returncode == 0 and "GONIO_STREAMING" in r.stderr and "sometimes" in r.stderr


@pytest.mark.parametrize("d", MODELS, ids=lambda d: d["type"])
def test_fortran_ordered_inputs_are_read_in_place_with_the_same_results(d):
    """Structure-of-arrays input (an (N, 3) array in Fortran order, e.g. the
    transpose of the (3, N) arrays Dr.Jit hands out) is read as columns, in
    place, and gives the same bits as the same values in C order; when both
    inputs are columns, the (N, 3) outputs are columns too (no transpose on
    either side), else rows."""
    b = gonio.load(d)
    rng = np.random.default_rng(8)
    for n in (1, 63, 65, 20011):
        wi, wo, u = _dirs(rng, n), _dirs(rng, n), rng.random((n, 3), dtype=np.float32)
        f, p, s = b.eval(wi, wo), b.pdf(wi, wo), b.sample(wo, u)
        assert np.any(f != 0) or n < 4
        layouts = {
            "fortran": (np.asfortranarray(wi), np.asfortranarray(wo), np.asfortranarray(u)),
            "(3, N).T": (np.ascontiguousarray(wi.T).T, np.ascontiguousarray(wo.T).T, np.ascontiguousarray(u.T).T),
            "mixed": (np.asfortranarray(wi), wo, np.asfortranarray(u)),
            "fortran float64": (np.asfortranarray(wi, np.float64), np.asfortranarray(wo, np.float64), np.asfortranarray(u, np.float64)),
        }
        for name, (a, c, uu) in layouts.items():
            if n > 1:
                assert not a.flags.c_contiguous, name
            g, q, t = b.eval(a, c), b.pdf(a, c), b.sample(c, uu)
            columns = n > 1 and name != "mixed"
            for out in (g, t.wi, t.weight):
                assert out.shape == (n, 3) and (out.flags.f_contiguous if columns else out.flags.c_contiguous), name
            for x, y in ((f, g), (p, q), (s.wi, t.wi), (s.weight, t.weight), (s.pdf, t.pdf), (s.lobe, t.lobe), (s.eta, t.eta)):
                np.testing.assert_array_equal(x, y, err_msg=f"{name}, n = {n}")


def test_core_functions_that_read_rows_refuse_fortran_order():
    """Where the core reads (N, k) rows, a Fortran-ordered array is refused
    by name rather than read column by column as if it were rows."""
    w = np.asfortranarray(np.random.default_rng(1).normal(size=(10, 3)).astype(np.float32))
    with pytest.raises(ValueError, match="'w' must be a C-contiguous array"):
        gonio._core.grid_cells(4, w)
    b = gonio.load({"type": "diffuse"})
    with pytest.raises(ValueError, match="'wi' must be a C-contiguous array"):
        b._core._eval_scalar_loop(w, np.ascontiguousarray(w))


def _misaligned(a: np.ndarray) -> np.ndarray:
    """A copy of float32 `a` whose data starts one byte past an aligned address."""
    buf = np.zeros(a.nbytes + 1, np.uint8)
    m = np.frombuffer(buf.data, dtype=a.dtype, count=a.size, offset=1).reshape(a.shape)
    m[...] = a
    assert not m.flags.aligned and m.flags.c_contiguous
    return m


def test_misaligned_arrays():
    """Issue #19: a misaligned float32 array gave numpy's TypeError 'The given array
    is not contiguous or is misaligned', naming no argument. The core now names
    it; the Python API copies such an array and gives the same numbers."""
    b = gonio.load(MODELS[1])
    rng = np.random.default_rng(3)
    wi, wo = _dirs(rng, 50), _dirs(rng, 50)
    u = rng.random((50, 3), dtype=np.float32)
    for name, call in (("wi", lambda: b._core.eval(_misaligned(wi), wo, False)),
                       ("wo", lambda: b._core.eval(wi, _misaligned(wo), False)),
                       ("wo", lambda: b._core.pdf(wi, _misaligned(wo), False)),
                       ("u", lambda: b._core.sample(wo, _misaligned(u), False)),
                       ("cos_theta_i", lambda: gonio._core.fresnel_dielectric(_misaligned(np.ones(5)), 1.5))):
        with pytest.raises(TypeError) as e:
            call()
        assert f"'{name}'" in str(e.value) and "misaligned" in str(e.value), str(e.value)
    assert np.array_equal(b.eval(_misaligned(wi), _misaligned(wo)), b.eval(wi, wo))
    assert np.array_equal(b.pdf(_misaligned(wi), wo), b.pdf(wi, wo))
    assert np.array_equal(b.sample(_misaligned(wo), _misaligned(u)).wi, b.sample(wo, u).wi)
