"""gonio.check and `gonio check`: correct BSDFs pass, broken ones fail exactly what they break."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gonio
import user_bsdfs as ub
from gonio.check import CHECKS

# Smaller counts than the defaults that still discriminate (a 10 % pdf error in
# one region gives p ~ 1e-30 with these), keeping the file fast.
FAST = dict(samples=200_000, grid=(20, 41), consistency_samples=20_000, furnace_samples=50_000,
            energy_theta=(0, 30, 60, 85, 89, 89.9), furnace_theta=(0, 45, 85))

# Lighter still for the loop over every registered model.
LIGHT = dict(FAST, samples=100_000, grid=(16, 33), energy_theta=(0, 45, 85, 89.9), furnace_theta=(0, 60),
             consistency_samples=10_000, albedo_samples=1 << 14)

NAMES = {m["name"] for m in gonio.models()}


def run_check(b, tmp_path=None, **kw):
    opts = dict(FAST)
    if tmp_path is not None:
        opts["plot_dir"] = str(tmp_path)
    opts.update(kw)
    return gonio.check(b, **opts)


# ---------------------------------------------------------------------------
# user BSDFs in Python


@pytest.mark.parametrize("make", [lambda: ub.Lambert(0.7), lambda: ub.GGX(0.3), lambda: ub.LambertPlusMirror()],
                         ids=["lambert", "ggx", "lambert+mirror"])
def test_correct_user_bsdfs_pass(make):
    rep = run_check(make())
    assert rep.passed, rep.to_text()
    assert [r.name for r in rep.rows] == list(CHECKS)
    assert all(r.verdict == "pass" for r in rep.rows), rep.to_text()


@pytest.mark.parametrize("make, broken", [
    # pdf() disagrees with what sample() draws by ±10 % in two 45° wedges; the record is self-consistent.
    (ub.PdfOffInOneRegion, {"chi2"}),
    # weight = f/pdf: the weight check, and the white furnace (mean weight 2ρ), which sees the same weights.
    (ub.WeightWithoutCosine, {"weight", "furnace"}),
    (ub.NotSymmetric, {"reciprocity"}),
    (ub.OverBright, {"energy"}),
    # Phong's original model: not reciprocal, and a beam from grazing wi gains energy.
    (ub.PhongOriginal, {"reciprocity", "energy"}),
], ids=["pdf-10%", "weight-no-cos", "asymmetric", "over-bright", "phong-original"])
def test_broken_user_bsdfs_fail_exactly_what_they_break(make, broken, tmp_path):
    rep = run_check(make(), tmp_path)
    assert set(rep.failed) == broken, rep.to_text()
    assert not rep.passed


def test_chi2_failure_figures_and_plot(tmp_path):
    rep = run_check(ub.PdfOffInOneRegion(), tmp_path, only=["chi2"], chi2_theta=(45,))
    row = rep["chi2"]
    assert row.verdict == "FAIL" and row.figure < 1e-10
    pngs = sorted(tmp_path.glob("chi2_*.png"))
    assert pngs and all(p.stat().st_size > 1000 for p in pngs)
    assert pngs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob("*.tmp*")), "no half-written files"
    # The same BSDF with the pdf fixed passes with the same statistics.
    assert run_check(ub.Lambert(), tmp_path, only=["chi2"], chi2_theta=(45,)).passed


def test_chi2_hard_failure_sample_where_pdf_is_zero():
    class HalfPdf(ub.Lambert):
        """pdf() = 0 for φ in the lower half-plane, but sample() still goes there."""

        def pdf(self, wi, wo):
            return np.where(wi[:, 1] < 0, 0.0, 2 * super().pdf(wi, wo))

        def sample(self, wo, u):
            s = super().sample(wo, u)
            s.pdf = s.wi[:, 2] / np.pi        # the record keeps the true density: the samples count
            return s

    rep = run_check(HalfPdf(), only=["chi2"], plots=False, chi2_theta=(45,))
    assert rep["chi2"].verdict == "FAIL"
    assert "where pdf = 0" in rep["chi2"].details


def test_chi2_hard_failure_pdf_integrating_above_one():
    class BigPdf(ub.Lambert):
        def pdf(self, wi, wo):
            return 1.5 * super().pdf(wi, wo)

    rep = run_check(BigPdf(), only=["chi2"], plots=False, chi2_theta=(45,))
    assert "integrates to 1.5" in rep["chi2"].details


def test_negative_and_nan_values_fail_finite():
    class Negative(ub.Lambert):
        def eval(self, wi, wo):
            f = super().eval(wi, wo)
            return np.where((wi[:, 2] > 0.999)[:, None], -f, f)

    class NaNAtGrazing(ub.Lambert):
        def eval(self, wi, wo):
            with np.errstate(invalid="ignore"):
                return super().eval(wi, wo) * (wi[:, 2:3] / wi[:, 2:3])   # 0/0 on the horizon

    for cls in (Negative, NaNAtGrazing):
        rep = run_check(cls(), only=["finite"])
        assert rep.failed == ["finite"], rep.to_text()
        assert rep["finite"].data["bad_eval"] > 0


def test_broken_method_is_a_failed_check_not_a_crash():
    class Raises(ub.Lambert):
        def pdf(self, wi, wo):
            raise RuntimeError("oops")

    rep = run_check(Raises(), only=["finite", "pdf"])
    assert rep.failed == ["finite", "pdf"]
    assert "RuntimeError: oops" in rep["pdf"].details


def test_not_a_bsdf_is_a_type_error():
    with pytest.raises(TypeError, match="sample"):
        gonio.check(object())
    with pytest.raises(ValueError, match="unknown check"):
        gonio.check(ub.Lambert(), only=["bogus"])


def test_report_text_and_json():
    rep = run_check(ub.OverBright(), only=["energy", "weight"])
    text = rep.to_text()
    assert "energy" in text and "FAIL" in text and "max ρ = 1.3000" in text
    d = json.loads(rep.to_json())
    assert d["passed"] is False and d["failed"] == ["energy"]
    assert [c["name"] for c in d["checks"]] == ["energy", "weight"]
    assert abs(d["checks"][0]["figure"] - 1.3) < 1e-3


def test_transmission_reciprocity_uses_eta_squared():
    """A diffuse transmitter obeying Veach's f(wi, wo)/η(wo)² = f(wo, wi)/η(wi)² passes; one that is
    plainly symmetric across the interface (f(wi, wo) = f(wo, wi)) does not, when η ≠ 1."""

    class Translucent:
        eta = 1.5

        def __init__(self, generalized=True):
            self.gen = generalized

        def eval(self, wi, wo):
            cross = wi[:, 2] * wo[:, 2] < 0
            # radiance mode (Veach 1997 §5.2): f(wi, wo) = c·η(wo)² with c symmetric
            e_o = np.where(wo[:, 2] < 0, self.eta, 1.0)
            scale = e_o ** 2 if self.gen else 1.0
            return np.repeat(np.where(cross, 0.1 * scale, 0.0)[:, None], 3, 1)

        def pdf(self, wi, wo):
            return np.where(wi[:, 2] * wo[:, 2] < 0, np.abs(wi[:, 2]) / np.pi, 0.0)

        def sample(self, wo, u):
            wi = ub.cosine_hemisphere(u[:, 1], u[:, 2]) * np.where(wo[:, 2:3] > 0, -1.0, 1.0)
            from types import SimpleNamespace
            pdf = self.pdf(wi, wo)
            return SimpleNamespace(wi=wi, weight=self.eval(wi, wo) * np.abs(wi[:, 2:3]) / pdf[:, None], pdf=pdf)

    good = run_check(Translucent(True), only=["reciprocity"])
    assert good.passed, good.to_text()
    assert "η = 1.5" in good["reciprocity"].details
    bad = run_check(Translucent(False), only=["reciprocity"])
    assert bad.failed == ["reciprocity"], bad.to_text()


# ---------------------------------------------------------------------------
# built-in models


def test_builtin_models_pass():
    for d in ({"type": "diffuse", "reflectance": [0.2, 0.5, 0.9]}, {"type": "conductor", "material": "Au"},
              {"type": "dielectric"}, {"type": "dielectric", "int_ior": 1.0, "ext_ior": 1.5}):
        rep = run_check(gonio.load(d))
        assert rep.passed, rep.to_text()


def test_delta_models_skip_chi2_with_a_reason_and_check_energy_by_weights():
    rep = run_check(gonio.load({"type": "dielectric"}))
    assert rep["chi2"].verdict == "skip" and "delta" in rep["chi2"].details
    # Lossless glass: everything that arrives leaves (importance weights R + T = 1).
    assert abs(rep["energy"].figure - 1.0) < 2e-3
    tinted = run_check(gonio.load({"type": "conductor", "specular_reflectance": 0.5}), only=["energy"])
    assert abs(tinted["energy"].figure - 0.5) < 1e-3


def _plausible_simple_models():
    out = []
    for m in gonio.models():
        if not m["plausible"] or m["nested"] or any(p["kind"] == "file" and p["default"] is None for p in m["params"]):
            continue
        out.append(m["name"])
    return out


@pytest.mark.parametrize("name", _plausible_simple_models())
def test_every_plausible_model_passes_with_defaults(name):
    try:
        b = gonio.load({"type": name})
    except ValueError as e:
        pytest.skip(f"{name} needs parameters: {e}")
    rep = gonio.check(b, **LIGHT)
    assert rep.passed, rep.to_text()


def test_phong_original_fails_reciprocity_and_energy():
    if "phong_original" not in NAMES:
        pytest.skip("model 'phong_original' is not registered on this branch")
    rep = run_check(gonio.load({"type": "phong_original"}), only=["reciprocity", "energy"])
    assert set(rep.failed) == {"reciprocity", "energy"}, rep.to_text()


def _phong_params(total):
    """A modified-Phong dictionary with ρd + ρs = total (parameter names read from the declaration)."""
    m = gonio.model("phong")
    names = [p["name"] for p in m["params"]]
    kd = next((n for n in names if "diffuse" in n or n in ("kd", "rho_d")), None)
    ks = next((n for n in names if "specular" in n or n in ("ks", "rho_s")), None)
    if kd is None or ks is None:
        pytest.skip(f"cannot tell the diffuse and specular albedo parameters of 'phong' among {names}")
    return {"type": "phong", kd: total / 2, ks: total / 2}


def test_modified_phong_over_one_fails_energy_only():
    if "phong" not in NAMES:
        pytest.skip("model 'phong' is not registered on this branch")
    try:
        b = gonio.load(_phong_params(1.2))
    except ValueError as e:
        pytest.skip(f"phong does not accept ρd + ρs = 1.2: {e}")
    rep = run_check(b)
    assert rep.failed == ["energy"], rep.to_text()
    assert gonio.check(gonio.load(_phong_params(0.9)), **FAST).passed


# ---------------------------------------------------------------------------
# the command line

REPO = Path(__file__).resolve().parents[1]


def gonio_cli(capsys, *args):
    """Run `gonio check ARGS` in-process: (exit status, stdout, stderr)."""
    from gonio.cli import main

    code = main(["check", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_pass_fail_and_bad_input(tmp_path, capsys):
    quick = ["--quick", "--only", "finite,energy,weight"]
    code, out, err = gonio_cli(capsys, '{"type": "diffuse", "reflectance": 0.8}', *quick)
    assert code == 0, out + err
    assert "PASSED" in out and "energy" in out
    code, out, err = gonio_cli(capsys, f"{REPO / 'tests' / 'user_bsdfs.py'}:OverBright", *quick, "--json")
    assert code == 1, out + err
    assert json.loads(out)["failed"] == ["energy"]
    f = tmp_path / "m.json"
    f.write_text(json.dumps({"type": "conductor", "material": "Cu"}))
    assert gonio_cli(capsys, str(f), *quick)[0] == 0
    for bad in ('{"type": "diffuse", "reflectance": 7}', '{"type": "difuse"}', str(tmp_path / "none.json"), "{not json",
                f"{REPO / 'tests' / 'user_bsdfs.py'}:NoSuchClass"):
        code, out, err = gonio_cli(capsys, bad, *quick)
        assert code == 2, (bad, out, err)
        assert "error" in err and "Traceback" not in err


def test_cli_exit_status_from_a_real_process():
    r = subprocess.run([sys.executable, "-m", "gonio.cli", "check", f"{REPO / 'tests' / 'user_bsdfs.py'}:OverBright",
                        "--quick", "--only", "energy"], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "FAILED" in r.stdout


def test_cli_sweep_within_declared_ranges(capsys):
    from gonio.cli.check import sweep_cases

    cases = sweep_cases({"type": "dielectric"}, 3, 27)
    iors = [c["int_ior"] for c in cases if "int_ior" in c]
    decl = {p["name"]: p for p in gonio.model("dielectric")["params"]}
    assert iors and all(decl["int_ior"]["ui_min"] <= v <= decl["int_ior"]["ui_max"] for v in iors)
    assert all("eta" not in c for c in cases)        # an optional alternative is not swept
    code, out, err = gonio_cli(capsys, '{"type": "diffuse"}', "--sweep", "2", "--quick", "--only", "energy,chi2")
    assert code == 0, out + err
    assert "2 of 2 parameter sets passed" in out


def test_near_delta_lobe_is_not_a_false_failure():
    """Rough refraction at η ≈ 1 (bk7 in a medium of 1.5) is a lobe ~1e-4 rad wide: χ² cannot
    resolve it on the grid and says so; the furnace and energy integrals must still find it."""
    if "roughdielectric" not in NAMES:
        pytest.skip("model 'roughdielectric' is not registered on this branch")
    rep = run_check(gonio.load({"type": "roughdielectric", "ext_ior": 1.5}), only=["energy", "chi2", "furnace"])
    assert rep.passed, rep.to_text()
    assert "too few" in rep["chi2"].details
    assert rep["energy"].figure > 0.99


# ---------------------------------------------------------------------------
# reciprocity against float32 noise


@pytest.mark.parametrize("alpha, seed", [(0.3, 19), (0.5, 19), (0.5, 29)])
def test_roughdielectric_is_reciprocal_despite_float32_noise(alpha, seed):
    """GGX roughdielectric: f·η² is symmetric (an independent float64 re-derivation finds p99 ≤ 2e-5),
    but in float32 its tail, where h = −(η wi + wo) nearly cancels, differs by up to 0.13 between
    f(wi, wo) and f(wo, wi). These seeds hit that tail in the fused (FMA) kernels and in the portable
    ones, whose rounding differs (raw worst 0.062/0.062, 0.099/0.099, 0.098/0.085 with the one-division
    formula; the seeds (0.5, 5) and (0.5, 8) of the three-division one no longer reach 0.05); the raw
    difference stays in the details."""
    if "roughdielectric" not in NAMES:
        pytest.skip("model 'roughdielectric' is not registered on this branch")
    b = gonio.load({"type": "roughdielectric", "distribution": "ggx", "alpha": alpha})
    row = gonio.check(b, only=["reciprocity"], seed=seed)["reciprocity"]
    assert row.verdict == "pass", row.details
    assert row.data["transmission_raw_worst"] > 0.05, "these seeds must hit the float32 tail (else the test shows nothing)"
    assert row.figure < 0.01


class SlightlyAsymmetric(ub.Lambert):
    """ρ/π (1 + 0.02 (cos θo − cos θi)): non-reciprocal by up to 2 %, everywhere and smoothly,
    far above float32 noise but small enough that a loose allowance would let it through."""

    def eval(self, wi, wo):
        return super().eval(wi, wo) * (1 + 0.02 * (wo[:, 2:3] - wi[:, 2:3]))


def test_small_real_asymmetry_still_fails_reciprocity():
    row = gonio.check(SlightlyAsymmetric(0.5), only=["reciprocity"])["reciprocity"]
    assert row.verdict == "FAIL", row.details
    assert 0.02 < row.figure < 0.05  # the formula's 0.04·|cos θo − cos θi| / f, noise not taken for it


def test_plastic_with_a_white_base_fails_energy_and_says_why():
    """Mitsuba 3's plastic at ρ = 1 reflects ~1.0012 (the F_dr fit): a true FAIL, named as known."""
    if "plastic" not in NAMES:
        pytest.skip("model 'plastic' is not registered on this branch")
    row = gonio.check(gonio.load({"type": "plastic", "diffuse_reflectance": 1.0}), only=["energy"])["energy"]
    assert row.verdict == "FAIL" and 1.0008 < row.figure < 1.002, row.details
    assert "known" in row.details and "Mitsuba" in row.details
    ok = gonio.check(gonio.load({"type": "plastic"}), only=["energy"])["energy"]
    assert ok.verdict == "pass" and "known" not in ok.details
