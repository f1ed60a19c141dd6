"""Near misses of the harness's own limits (issue 30's sweep of spine_ref/harness/): the golden
check's tolerance per group (rtol × max(1, max|golden|)), the de-duplication of method-of-steps
breakpoints (1e−12 of the span) and the oracle's plausibility gate (1e6 × max(1, max|reference|)).
Each: the value written out here from its stated derivation, an entry 2× beyond it named, 0.5×
not — on both sides of a max(1, ·) floor where there is one. A limit loosened tenfold goes red.
Synthetic arrays, milliseconds."""
from __future__ import annotations

import numpy as np
import pytest

from spine_ref.harness import golden, oracle
from verification_tasks.registry import get_task

#: the stated tolerances (spine_ref/harness/golden.py): same code and inputs → BLAS/ordering
#: round-off ~1e−15, 1e−11 generous for it; solver groups at their solvers' tolerance
STATED_RTOL = {"5.1": 1e-11, "9.2": 1e-11, "12.4": 1e-5, "15.1": 1e-2, "16.1": 1e-2}


@pytest.mark.parametrize("tid", STATED_RTOL)
def test_golden_tolerance_of_each_group_is_its_stated_one(tid):
    assert golden.rtol_of(get_task(tid)) == STATED_RTOL[tid]


@pytest.mark.parametrize("tid", ["5.1", "12.4", "15.1"])
@pytest.mark.parametrize("big", [False, True])
@pytest.mark.parametrize("times, beyond", [(2.0, True), (0.5, False)])
def test_golden_check_at_its_edge(tid, big, times, beyond):
    """One entry moved by times × rtol × max(1, max|golden|): magnitudes 0.3 (the floor 1) and
    40 (the scale), real and complex."""
    rtol = STATED_RTOL[tid]
    g = np.array([0.3, -0.1, 0.2]) * (40 / 0.3 if big else 1.0)
    scale = max(1.0, float(np.max(np.abs(g))))
    for gold, new in ((g, g + np.array([0.0, times * rtol * scale, 0.0])),
                      (g + 0j, g + np.array([0.0, 1j * times * rtol * scale, 0.0]))):
        d = golden.array_differences({"x": gold}, {"x": new}, golden.rtol_of(get_task(tid)))
        assert len(d) == 1 and d[0]["beyond"] is beyond, d
        assert d[0]["change"] == pytest.approx(times * rtol, rel=1e-3)


@pytest.mark.parametrize("gap, kept", [(2e-12, True), (0.5e-12, False)])
def test_breakpoint_dedupe_at_its_edge(gap, kept):
    """Two times closer than 1e−12 of the span are one breakpoint (the first kept); 2e−12 of the
    span apart are two (a real extra step the judge must see). Span 7 s, not 1: the limit is
    relative to it."""
    t = np.linspace(0.0, 7.0, 101)
    D = np.cos(t)
    t2 = np.insert(t, 51, t[50] + gap * 7.0)
    D2 = np.insert(D, 51, -5.0)
    tt, DD = golden.dedupe_steps(t2, D2)
    assert tt.shape == ((102,) if kept else (101,))
    assert (-5.0 in DD) is kept


@pytest.mark.parametrize("big", [False, True])
@pytest.mark.parametrize("times, flagged", [(2.0, True), (0.5, False)])
def test_plausibility_gate_at_its_edge(big, times, flagged):
    """An entry beyond 1e6 × max(1, max|reference|) is not compared (the gate's stated factor:
    every tolerance is ≤ 1e−1 relative, so no correct answer is within 1e6 of it). Task 8.2's
    force F (reference max |F| = 200 N: the scale) and its load points (≤ 0.3 m: the floor 1)."""
    key = "F" if big else "Ea_points"
    gold = oracle.golden_values("8.2")
    g = np.asarray(gold[key], dtype=float)
    scale = max(1.0, float(np.max(np.abs(g))))
    assert (scale > 1.0) is big
    v = g.copy()
    v.flat[0] = times * 1e6 * scale
    problems = oracle.plausibility("8.2", {key: v}, {})
    assert bool(problems) is flagged, problems


@pytest.mark.parametrize("times, located", [(0.2, True), (0.05, False), (2.0, True)])
def test_largest_error_located_only_above_a_tenth_of_the_tolerance(times, located):
    """A check names where its largest error sits only when the error is above a tenth of the
    tolerance (below, it is round-off's choice and would differ between machines, issue 19): 0.2×
    located, 0.05× only the array and its size."""
    from verification_tasks.registry import compare
    ref = np.linspace(-1.0, 1.0, 10)
    cand = ref.copy()
    cand[6] += times * 1e-12
    c = compare("x", cand, ref, 1e-12, "made up")
    assert c.detail.startswith("largest at") is located, c.detail
    assert c.passed is (times <= 1.0)


@pytest.mark.parametrize("times, refused", [(2.0, True), (0.5, False)])
def test_reference_xlsx_reader_limit_is_on_the_total_at_its_edge(tmp_path, times, refused):
    """The reference .xlsx reader refuses a workbook declaring more than 64 MiB uncompressed in
    total (the shipped ones are ~100 KB): four members of times × 16 MiB each — 2× refused before
    a part is read, 0.5× not refused by the limit (it then fails as not a workbook)."""
    import zipfile
    from verification_tasks.references import xlsx_reader
    p = tmp_path / "bomb.xlsx"
    blob = bytes(int(times * (16 << 20)))
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for k in range(4):
            z.writestr(f"xl/media/part{k}.bin", blob)
    with pytest.raises((ValueError, KeyError)) as e:
        xlsx_reader.read_sheets(p)
    assert ("over the limit of 67,108,864" in str(e.value)) is refused, str(e.value)


@pytest.mark.parametrize("n, ok", [(63, True), (64, False)])
def test_matlab_name_length_limit_at_its_edge(n, ok):
    """An array name maps to a MATLAB identifier of at most 63 characters (MATLAB's
    namelengthmax): 63 passes, 64 is refused naming the array."""
    from spine_ref.harness import oracle
    name = "a" * n
    if ok:
        assert oracle.matlab_name(name) == name
    else:
        with pytest.raises(ValueError, match="longer than MATLAB's 63"):
            oracle.matlab_name(name)
