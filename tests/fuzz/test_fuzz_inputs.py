"""Hostile input (issue 17): every bad file or option is one line and exit code 2.

Hypothesis generates inputs for each format carpus reads (``subject.json``, the EMG
parameters JSON, motion tables, PCSA CSV, HD-EMG sidecars and arrays) and for the
CLI's numeric options. The CLI runs in-process through ``carpus.cli.main.main`` with
numpy's default floating-point handling (as a user's shell has it). For every case:

* the exit code is 0 with finite outputs (tables finite wherever the run says it
  solved the frame; JSON strict, without NaN), or 2 with exactly one
  ``carpus: error: ...`` line on stderr (``carpus: warning: ...`` lines aside);
* no traceback;
* nothing is left in the output folder after an error, and no ``.tmp`` file anywhere;
* the run ends in a bounded time (a hang guard, :mod:`fuzz_limits`).

Readers that only the library reaches (``load_subject``, the parameters and PCSA
validators) are driven directly: they must return or raise a one-line
:class:`carpus.errors.CarpusError`.

The seeded cases are those of issue 17 in this suite's scope. Default: about 250
cases in total (under a minute on 2 cores); ``CARPUS_FUZZ_EXAMPLES=N`` runs N
generated cases per strategy (nightly).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tarfile
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from carpus.cli.main import main
from carpus.errors import CarpusError
from carpus.io import read_table
from fuzz.fuzz_limits import bounded_run

_NIGHTLY = int(os.environ.get("CARPUS_FUZZ_EXAMPLES", "0"))
# hypothesis's failure report imports a module that warns DeprecationWarning; with the
# suite's "warnings are errors" that would hide the falsifying example
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _settings(default: int) -> settings:
    return settings(max_examples=_NIGHTLY or default, deadline=None, derandomize=not _NIGHTLY,
                    database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


# ----------------------------------------------------------------------------- the contract

_NAN_OK = {"jrf_x_N", "jrf_y_N", "jrf_z_N", "alpha_deg", "beta_deg"}  # all NaN without JRF data


def run_cli(args: list[str]) -> tuple[int, str, str]:
    """``main(args)`` with stdout/stderr captured and numpy's default error handling, in
    a bounded time (:func:`fuzz_limits.bounded_run`)."""
    out, err = io.StringIO(), io.StringIO()
    argv = [str(a) for a in args]
    with bounded_run(argv), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            np.errstate(all="warn", under="ignore"):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _finite_outputs(folder: Path) -> None:
    status = None
    jrf = folder / "jrf.sto"
    if jrf.is_file():
        status = read_table(jrf).column("status")
    for path in sorted(folder.rglob("*")):
        if path.suffix in (".sto", ".mot"):
            table = read_table(path)
            rows = np.ones(table.n_rows, bool)
            if status is not None and table.n_rows == status.size:
                rows = status == 0
            for j, label in enumerate(table.labels):
                col = table.data[rows, j]
                if label in _NAN_OK and np.all(np.isnan(table.data[:, j])):
                    continue
                assert np.all(np.isfinite(col)), f"{path}: column {label!r} is not finite"
        elif path.suffix == ".json":
            json.loads(path.read_text(), parse_constant=lambda c, p=path: pytest.fail(f"{p}: {c}"))


def check_contract(code: int, out: str, err: str, output: Path) -> None:
    """Exit 0 with finite outputs, or 2 with one error line and nothing left behind."""
    assert "Traceback" not in err and "Traceback" not in out, err
    assert code in (0, 2), f"exit code {code}: {err}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    # "carpus: warning: ..." and notes ("carpus: compiling the numba kernels ...",
    # progress lines of a long run) are allowed; anything else is an error line
    errors = [ln for ln in lines if ln.startswith("carpus: error: ") or not ln.startswith("carpus: ")]
    if code == 2:
        assert len(errors) == 1 and errors[0].startswith("carpus: error: "), err
        assert not output.exists() or not any(output.iterdir()), sorted(output.iterdir())
    else:
        assert not errors, err
        assert output.is_dir() and any(output.iterdir())
        _finite_outputs(output)
    tmp = [p for p in output.parent.rglob("*.tmp")]
    assert not tmp, tmp


def check_library_error(exc: BaseException) -> None:
    assert isinstance(exc, CarpusError), f"{type(exc).__name__}: {exc}"
    assert "\n" not in str(exc) and str(exc).strip(), repr(str(exc))


@contextlib.contextmanager
def workdir():
    with tempfile.TemporaryDirectory(prefix="carpus-fuzz-") as d:
        yield Path(d)


# ----------------------------------------------------------------------------- values

_WEIRD = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=12),
    st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(-3, 3), max_size=2),
)


def _dump(doc: object, tokens: bool) -> str:
    """JSON text; with ``tokens`` a number may be written as NaN or Infinity."""
    text = json.dumps(doc)
    if tokens:
        text = text.replace("2048.0", "NaN", 1).replace("0.015", "Infinity", 1)
    return text


def _mutate(doc: dict, data: st.DataObject) -> dict:
    """Replace, drop or add a field, at the top or one level down."""
    doc = json.loads(json.dumps(doc))
    for _ in range(data.draw(st.integers(1, 2), label="n_mutations")):
        target = doc
        key = data.draw(st.sampled_from(sorted(doc)), label="key")
        value = target[key]
        if isinstance(value, list) and value and isinstance(value[0], dict) and data.draw(
                st.booleans(), label="deeper"):
            target = value[data.draw(st.integers(0, len(value) - 1), label="index")]
            key = data.draw(st.sampled_from(sorted(target) + ["extra"]), label="subkey")
        elif isinstance(value, dict) and value and data.draw(st.booleans(), label="deeper"):
            target = value
            key = data.draw(st.sampled_from(sorted(value)), label="subkey")
        action = data.draw(st.sampled_from(["replace", "drop"]), label="action")
        if action == "drop":
            target.pop(key, None)
        else:
            target[key] = data.draw(_WEIRD, label="value")
    return doc


def _write_bytes(path: Path, text: str, data: st.DataObject) -> None:
    """``text`` as UTF-8, sometimes with a Latin-1 byte or a NUL spliced in."""
    raw = text.encode("utf-8")
    kind = data.draw(st.sampled_from(["utf8"] * 6 + ["latin1", "nul", "empty"]), label="bytes")
    if kind == "latin1":
        k = data.draw(st.integers(0, len(raw)), label="at")
        raw = raw[:k] + b"\xe9\xff" + raw[k:]
    elif kind == "nul":
        raw = raw + b"\x00\x01"
    elif kind == "empty":
        raw = b""
    path.write_bytes(raw)


# ----------------------------------------------------------------------------- subject.json


@pytest.fixture(scope="module")
def subject_folder(tmp_path_factory):
    from emg.emg_helpers import small_subject

    from carpus.emg import write_subject

    folder = tmp_path_factory.mktemp("subject") / "s"
    write_subject(small_subject(), folder)
    return folder


def _load_subject_contract(folder: Path) -> None:
    from carpus.emg import load_subject

    with warnings.catch_warnings(), np.errstate(all="warn", under="ignore"):
        warnings.simplefilter("ignore")
        try:
            sub = load_subject(folder)
        except Exception as exc:  # noqa: BLE001 - the contract is what is checked
            check_library_error(exc)
            return
    for tr in sub.trials:
        assert np.all(np.isfinite(tr.excitation)) and np.all(np.isfinite(tr.kinematics.length))


@given(data=st.data())
@_settings(50)
def test_subject_json(subject_folder, data):
    path = subject_folder / "subject.json"
    original = path.read_bytes()
    try:
        doc = _mutate(json.loads(original), data)
        _write_bytes(path, _dump(doc, data.draw(st.booleans(), label="tokens")), data)
        with bounded_run(doc):
            _load_subject_contract(subject_folder)
    finally:
        path.write_bytes(original)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.update(model_rate_hz="100"), "field model_rate_hz: Input should be a valid number"),
    (lambda d: d.update(groups=3), "field groups: Input should be a valid dictionary"),
    (lambda d: d.update(trials=[{"emg_samples": 10}]), "field trials[0]"),
    (lambda d: d.update(trials=["trial1", "trial1"]), "trial 'trial1' appears twice"),
    (lambda d: d["groups"].update(CST_FLE=["FCR", "XYZ"]), "unknown MTU 'XYZ'"),
    (lambda d: d.update(posture_rad={"deviation": 45.0}), "degrees given as radians"),
    (lambda d: d.update(emg_rate_hz=1e-3), "field emg_rate_hz: Input should be greater than"),
])
def test_subject_json_seeds(subject_folder, edit, message):
    from carpus.emg import load_subject

    path = subject_folder / "subject.json"
    original = path.read_bytes()
    try:
        doc = json.loads(original)
        edit(doc)
        path.write_text(json.dumps(doc))
        with pytest.raises(CarpusError, match=message.replace("[", r"\[").replace("]", r"\]")) \
                as err:
            load_subject(subject_folder)
        assert "subject.json" in str(err.value) and "\n" not in str(err.value)
    finally:
        path.write_bytes(original)


def test_subject_json_not_utf8_and_nan_angles(subject_folder):
    from carpus.emg import load_subject
    from carpus.io import table_from_arrays, write_table

    path = subject_folder / "subject.json"
    original = path.read_bytes()
    try:
        path.write_bytes(original.replace(b"synthetic", b"synth\xe9tic", 1))
        with pytest.raises(CarpusError, match=r"subject.json: not UTF-8 text \(byte 0xe9"):
            load_subject(subject_folder)
    finally:
        path.write_bytes(original)
    ang = subject_folder / "trial2_angle.mot"
    saved = ang.read_bytes()
    try:
        t = read_table(ang)
        col = t.column("flexion").copy()
        col[3] = np.nan
        write_table(table_from_arrays(t.time, {"flexion": col}, in_degrees=True), ang)
        with pytest.raises(CarpusError, match=r"trial2_angle.mot: column 'flexion' row 4: nan"):
            load_subject(subject_folder)
        write_table(table_from_arrays(t.time, {"flexion": t.column("flexion")}), ang)
        with pytest.raises(CarpusError, match="angle unit is not stated"):
            load_subject(subject_folder)
    finally:
        ang.write_bytes(saved)


# ----------------------------------------------------------------------------- parameters JSON


@given(data=st.data())
@_settings(50)
def test_parameters_json(data):
    from carpus.emg.forward import SubjectParameters, default_parameters
    from carpus.io.validate import read_parameters_document

    doc = _mutate(default_parameters().to_dict(), data)
    with workdir() as d:
        path = d / "p.json"
        _write_bytes(path, _dump(doc, data.draw(st.booleans(), label="tokens")), data)
        try:
            with bounded_run(doc):
                checked = read_parameters_document(path)
        except Exception as exc:  # noqa: BLE001
            check_library_error(exc)
            return
    # what the schema accepts, the library can build
    try:
        params = SubjectParameters.from_dict(checked)
    except CarpusError as exc:  # e.g. an unknown curve family: still one line
        check_library_error(exc)
        return
    assert np.all(np.isfinite(params.c1))


def test_parameters_json_seeds(tmp_path):
    from carpus.emg.forward import default_parameters
    from carpus.io.validate import read_parameters_document

    d = default_parameters().to_dict()
    d["muscles"][1]["name"] = d["muscles"][0]["name"]
    (tmp_path / "dup.json").write_text(json.dumps(d))
    with pytest.raises(CarpusError, match="muscle 'ECRL' appears twice"):
        read_parameters_document(tmp_path / "dup.json")
    (tmp_path / "nan.json").write_text(json.dumps(default_parameters().to_dict()).replace(
        "0.015", "NaN"))
    with pytest.raises(CarpusError, match="field delay_s: Input should be a finite number; got nan"):
        read_parameters_document(tmp_path / "nan.json")


# ----------------------------------------------------------------------------- motion tables


@st.composite
def motion_texts(draw) -> tuple[str, str, list[str]]:
    """(suffix, file text, extra CLI options) of a motion for monsabert2018."""
    suffix = draw(st.sampled_from([".mot", ".csv"]))
    labels = ["time", "flexion", "deviation"]
    change = draw(st.sampled_from(["none"] * 4 + ["duplicate", "drop", "extra", "empty"]))
    if change == "duplicate":
        labels.append("flexion")
    elif change == "drop":
        labels.remove("deviation")
    elif change == "extra":
        labels.append("elbow")
    elif change == "empty":
        labels.append("")
    n = draw(st.integers(0, 8))
    t = list(np.arange(n) * 0.01)
    tmode = draw(st.sampled_from(["ok"] * 5 + ["reverse", "repeat", "nan", "tiny"]))
    if n > 2 and tmode == "reverse":
        t = t[::-1]
    elif n > 2 and tmode == "repeat":
        t[2] = t[1]
    elif n > 2 and tmode == "nan":
        t[1] = float("nan")
    elif n > 2 and tmode == "tiny":
        t[2] = t[1] + 1e-12
    vmode = draw(st.sampled_from(["deg"] * 4 + ["rad", "huge", "alternate", "nan", "inf",
                                                  "random", "text"]))
    rows = []
    for k in range(n):
        cells = [repr(float(t[k]))]
        for j, _ in enumerate(labels[1:]):
            if vmode == "deg":
                v = f"{20.0 * np.sin(k + j):.6g}"
            elif vmode == "rad":
                v = f"{0.3 * np.sin(k + j):.6g}"
            elif vmode == "huge":
                v = "1e10"
            elif vmode == "alternate":
                v = "1e10" if k % 2 else "0"
            elif vmode in ("nan", "inf"):
                v = vmode if k == 1 else "0"
            elif vmode == "random":
                v = repr(draw(st.floats(allow_nan=True, allow_infinity=True)))
            else:
                v = draw(st.sampled_from(["abc", "", "1_0", "0x10", "1,5"]))
            cells.append(v)
        rows.append(cells)
    flags = draw(st.sampled_from([[], ["yes"], ["no"], ["yes", "no"], ["yes", "yes"], ["maybe"]]))
    cli = draw(st.sampled_from([[], [], ["--degrees"], ["--radians"]]))
    if suffix == ".mot":
        head = ["Coordinates", "version=1", f"nRows={n}", f"nColumns={len(labels)}"]
        head += [f"inDegrees={f}" for f in flags] + ["endheader", "\t".join(labels)]
        body = ["\t".join(r) for r in rows]
    else:
        head = [f"# inDegrees={f}" for f in flags] + [",".join(labels)]
        body = [",".join(r) for r in rows]
    return suffix, "\n".join(head + body) + "\n", cli


@given(case=motion_texts(), data=st.data())
@_settings(30)
def test_static_opt_motion_files(case, data):
    suffix, text, cli = case
    with workdir() as d:
        motion = d / f"task{suffix}"
        _write_bytes(motion, text, data)
        out = d / "out"
        code, so, se = run_cli(["static-opt", "--motion", motion, "--no-jrf", *cli,
                                "--max-memory", "256M", "-o", out])
        check_contract(code, so, se, out)


def _mot(path: Path, header: list[str], labels: list[str], rows: list[list[float]]) -> Path:
    lines = ["Coordinates", "version=1", *header, "endheader", "\t".join(labels)]
    lines += ["\t".join(repr(float(v)) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


_T = [0.0, 0.01, 0.02, 0.03, 0.04]


@pytest.mark.parametrize(("header", "labels", "rows", "extra", "message"), [
    (["inDegrees=yes"], ["time", "flexion", "flexion", "deviation"],
     [[t, 1, 2, 0] for t in _T], [], "column 'flexion' appears twice"),
    (["inDegrees=yes", "inDegrees=no"], ["time", "flexion", "deviation"],
     [[t, 1, 0] for t in _T], [], "contradicts an earlier inDegrees=yes"),
    ([], ["time", "flexion", "deviation"], [[t, 40, 0] for t in _T], [],
     "the angle unit is not stated"),
    (["inDegrees=no"], ["time", "flexion", "deviation"], [[t, 40, 0] for t in _T], [],
     ("40 rad is beyond the coordinate's range [-90, 90] deg by more than 45 deg; degrees "
      "read as radians?")),
    (["inDegrees=yes"], ["time", "flexion", "deviation"],
     [[t, 1e10 * (k % 2), 0] for k, t in enumerate(_T)], [], "1e+10 deg is beyond"),
    (["inDegrees=yes"], ["time", "flexion", "deviation"],
     [[t, np.nan if k == 2 else 0, 0] for k, t in enumerate(_T)], [],
     "column 'flexion' row 3: nan is not finite"),
    (["inDegrees=yes"], ["time", "flexion", "deviation"], [[t, 1, 0] for t in _T],
     ["--radians"], "the file says inDegrees=yes but --radians was given"),
    (["inDegrees=yes"], ["time", "flexion", "deviation"],
     [[t, 1, 0] for t in [0, 0.01, 0.01, 0.02]], [], "column 'time' does not increase at row 3"),
])
def test_motion_seeds(tmp_path, header, labels, rows, extra, message):
    mot = _mot(tmp_path / "m.mot", header, labels, rows)
    out = tmp_path / "out"
    code, so, se = run_cli(["static-opt", "--motion", mot, *extra, "-o", out])
    check_contract(code, so, se, out)
    assert code == 2 and message in se, se


def test_motion_without_unit_runs_with_degrees_on_the_cli(tmp_path):
    mot = _mot(tmp_path / "m.mot", [], ["time", "flexion", "deviation"],
               [[t, 10 * t, 0] for t in _T])
    out = tmp_path / "out"
    code, so, se = run_cli(["static-opt", "--motion", mot, "--degrees", "--no-jrf", "-o", out])
    check_contract(code, so, se, out)
    assert code == 0


# ----------------------------------------------------------------------------- PCSA CSV


@given(data=st.data())
@_settings(50)
def test_pcsa_csv(monsabert, data):
    from carpus.io.validate import read_pcsa_csv

    names = list(monsabert.muscle_names)
    header = data.draw(st.sampled_from(["muscle,pcsa_cm2", "pcsa_cm2,muscle", "muscle,pcsa",
                                        "muscle,pcsa_cm2,pcsa_cm2", "", "muscle"]), label="header")
    rows = data.draw(st.lists(st.tuples(
        st.sampled_from([*names, "XYZ", "", " ECU "]),
        st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                  st.sampled_from(["3.7", "0", "-1", "abc", "", "1e400", "5000"]))),
        max_size=5), label="rows")
    text = header + "\n" + "".join(f"{m},{v}\n" for m, v in rows)
    with workdir() as d:
        path = d / "pcsa.csv"
        _write_bytes(path, text, data)
        try:
            with bounded_run(text):
                out = read_pcsa_csv(path, names)
        except Exception as exc:  # noqa: BLE001
            check_library_error(exc)
            return
    assert out and all(np.isfinite(v) and v > 0 for v in out.values())
    assert set(out) <= set(names)


@pytest.mark.parametrize(("text", "message"), [
    (b"muscle,pcsa_cm2\nECU,3.7\nECU,2.0\n", "line 3: field 'muscle': 'ECU' appears twice"),
    (b"muscle,pcsa_cm2\nECU,3.7\xe9\n", "not UTF-8 text (byte 0xe9 at offset 23)"),
    (b"muscle,pcsa_cm2\nECU,nan\n", "field 'pcsa_cm2': 'nan' must be a finite number"),
])
def test_pcsa_seeds_through_the_cli(tmp_path, text, message):
    path = tmp_path / "pcsa.csv"
    path.write_bytes(text)
    out = tmp_path / "out"
    code, so, se = run_cli(["compare-datasets", "--variant", f"pcsa={path}", "-o", out])
    check_contract(code, so, se, out)
    assert code == 2 and message in se, se


# ----------------------------------------------------------------------------- HD-EMG


def _sidecar(**changes) -> dict:
    doc = {"format": "carpus.hdemg/1", "sample_rate_hz": 2048.0, "units": "V", "t0_s": 0.0,
           "orientation": "samples_by_channels",
           "grids": [{"name": "CST_FLE", "layout": "GR08MM1305"}]}
    doc.update(changes)
    return doc


@st.composite
def hdemg_arrays(draw) -> np.ndarray:
    kind = draw(st.sampled_from(["float", "float", "int16", "complex", "str", "structured",
                                 "bool"]))
    n = draw(st.sampled_from([0, 1, 7, 600]))
    m = draw(st.sampled_from([64, 64, 63, 128]))
    shape = draw(st.sampled_from([(n, m), (m, n), (n,), (n, m, 1)]))
    rng = np.random.default_rng(draw(st.integers(0, 3)))
    x = rng.normal(0, 1e-5, size=shape)
    if kind == "float" and x.size and draw(st.booleans()):
        x.flat[draw(st.integers(0, x.size - 1))] = draw(st.sampled_from([np.nan, np.inf]))
    if kind == "int16":
        return (x * 1e8).astype(np.int16)
    if kind == "complex":
        return x + 1j * x
    if kind == "str":
        return x.astype(str)
    if kind == "structured":
        return np.zeros(n, dtype=[("a", "f8"), ("b", "i4")])
    if kind == "bool":
        return x > 0
    return x


@given(array=hdemg_arrays(), data=st.data())
@_settings(25)
def test_hdemg_sidecar_and_arrays(array, data):
    doc = _mutate(_sidecar(), data) if data.draw(st.booleans(), label="mutate") else _sidecar()
    with workdir() as d:
        npy = d / "rec.npy"
        np.save(npy, array, allow_pickle=False)
        _write_bytes(d / "rec.json", _dump(doc, data.draw(st.booleans(), label="tokens")), data)
        out = d / "out"
        code, so, se = run_cli(["hdemg", "decompose", npy, "--iterations", "2", "--extension", "2",
                                "-o", out])
        check_contract(code, so, se, out)


def _otb(path: Path, channels: int) -> Path:
    xml = (f'<Device Name="QUATTROCENTO" SampleFrequency="2048" DeviceTotalChannels="{channels}"'
           ' ad_bits="16"><Channels></Channels></Device>').encode()
    with tarfile.open(path, "w") as tar:
        for name, payload in (("acq.sig", b"\x00\x00" * 8), ("acq.xml", xml)):
            info = tarfile.TarInfo(name)
            info.size = len(payload)
            tar.addfile(info, io.BytesIO(payload))
    return path


@pytest.mark.parametrize(("case", "message"), [
    ("t0_nan", "field t0_s: Input should be a finite number; got nan"),
    ("t0_str", "field t0_s: Input should be a valid number; got 'zero'"),
    ("tiny_rate", "field sample_rate_hz: Input should be greater than or equal to 100"),
    ("str_array", "dtype <U"),
    ("complex_array", "complex values"),
    ("structured_array", "structured array"),
    ("otb_zero_channels", "DeviceTotalChannels=0; need at least 1"),
])
def test_hdemg_seeds(tmp_path, case, message):
    npy = tmp_path / "rec.npy"
    x = np.zeros((3000, 64))
    side = _sidecar()
    if case == "t0_nan":
        text = json.dumps(side).replace('"t0_s": 0.0', '"t0_s": NaN')
    else:
        if case == "t0_str":
            side["t0_s"] = "zero"
        elif case == "tiny_rate":
            side["sample_rate_hz"] = 1e-3
        text = json.dumps(side)
    if case == "str_array":
        x = x.astype(str)
    elif case == "complex_array":
        x = x + 1j
    elif case == "structured_array":
        x = np.zeros(10, dtype=[("a", "f8")])
    np.save(npy, x)
    (tmp_path / "rec.json").write_text(text)
    target = _otb(tmp_path / "rec.otb+", 0) if case == "otb_zero_channels" else npy
    out = tmp_path / "out"
    code, so, se = run_cli(["hdemg", "decompose", target, "-o", out])
    check_contract(code, so, se, out)
    assert code == 2 and message in se, se


@pytest.mark.parametrize(("text", "message"), [
    ("garbage{", "not valid JSON"),
    ('{"n_samples": 10}', "field sample_rate_hz: Field required"),
    ('{"sample_rate_hz": "fast"}', "field sample_rate_hz: Input should be a valid number"),
])
def test_decomposition_json_seeds(tmp_path, text, message):
    folder = tmp_path / "dec"
    folder.mkdir()
    (folder / "decomposition.json").write_text(text)
    (folder / "discharges.csv").write_text("group,unit,time_s\nCST_FLE,0,0.5\n")
    (tmp_path / "truth.csv").write_text("group,unit,time_s\nCST_FLE,0,0.5\n")
    code, _, se = run_cli(["hdemg", "score", folder, "--truth", tmp_path / "truth.csv"])
    assert code == 2 and message in se and "Traceback" not in se, se
    assert not (folder / "score.csv").exists()


# ----------------------------------------------------------------------------- numeric options

_NUMBERS = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e9", "1e300", "1e-300", "abc", "",
                     "1e6", "-0"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)
_SMALL = st.one_of(st.sampled_from(["nan", "inf", "0", "-1", "1e9", "abc"]),
                   st.floats(min_value=-1.0, max_value=0.05).map(repr))


@st.composite
def cli_options(draw) -> list[str]:
    """A command with one or two hostile numeric options (runs kept short)."""
    cmd = draw(st.sampled_from(["static-opt", "static-opt", "tremor", "simulate", "hdemg-synth"]))
    if cmd == "static-opt":
        opt = draw(st.sampled_from(["--rate", "--sine"]))
        return ["static-opt", opt, draw(_NUMBERS), "--no-jrf", "--max-memory", "64M"]
    if cmd == "tremor":
        opt = draw(st.sampled_from(["--burst-frequency", "--pulse-frequency", "--rtol",
                                    "--atol", "--duration"]))
        value = draw(_SMALL if opt == "--duration" else _NUMBERS)
        args = ["tremor", opt, value]
        return args if opt == "--duration" else [*args, "--duration", "0.02"]
    if cmd == "simulate":
        opt = draw(st.sampled_from(["--duration", "--report-interval", "--rtol",
                                    "--default-excitation"]))
        value = draw(_SMALL if opt == "--duration" else _NUMBERS)
        args = ["simulate", "monsabert2018", "-e", "ECRB=0.2", "--curves", "thelen2003",
                opt, value]
        return args if opt == "--duration" else [*args, "--duration", "0.02"]
    opt = draw(st.sampled_from(["--duration", "--units", "--snr"]))
    value = draw(_SMALL if opt == "--duration" else _NUMBERS)
    args = ["hdemg", "synth", opt, value]
    return args if opt == "--duration" else [*args, "--duration", "0.05"]


@given(args=cli_options())
@_settings(30)
def test_cli_numeric_options(args):
    with workdir() as d:
        out = d / "out"
        code, so, se = run_cli([*args, "-o", out])
        check_contract(code, so, se, out)


@pytest.mark.parametrize(("args", "message"), [
    (["static-opt", "--rate", "1e9"], "static-opt: 1000000001 frames needs about"),
    (["static-opt", "--sine", "1e6"], "1e+06 deg is beyond the coordinate's range"),
    (["tremor", "--burst-frequency", "1e9"], "tremor: 5 s with 1e+09-Hz bursts needs about"),
    (["tremor", "--rtol", "1e-300"], "below machine precision"),
    (["static-opt", "--model", "yao2012"],
     "every muscle's moment arm about 'pro_sup' is >= 0"),
    (["static-opt", "--bogus"], "No such option: --bogus"),
    (["tremor", "--duration", "many"], "Invalid value for '--duration'"),
    (["static-opt", "--max-memory", "lots"], "invalid --max-memory 'lots'"),
])
def test_option_seeds(tmp_path, args, message):
    out = tmp_path / "out"
    code, so, se = run_cli([*args, "-o", out])
    check_contract(code, so, se, out)
    assert code == 2 and message in se, se


@pytest.mark.parametrize("budget", ["0", "-5"])
def test_emg_calibrate_budget_seeds(tmp_path, budget):
    """``emg calibrate --max-evaluations 0`` (or less) ran and wrote parameters (issue 17)."""
    out = tmp_path / "p.json"
    code, so, se = run_cli(["emg", "calibrate", tmp_path / "no-subject", "--trials", "1",
                            "--max-evaluations", budget, "-o", out])
    assert code == 2 and f"--max-evaluations must be in 1..1e8; got {budget}" in se, se
    assert se.count("\n") == 1 and "Traceback" not in se and not out.exists()


def test_yao2012_static_opt_works_on_the_coordinates_its_muscles_move(tmp_path):
    out = tmp_path / "out"
    code, so, se = run_cli(["static-opt", "--model", "yao2012", "--coordinates",
                            "flexion,deviation", "-o", out])
    check_contract(code, so, se, out)
    assert code == 0 and np.all(np.isfinite(read_table(out / "forces.sto").data))


def test_cleanup_of_the_output_folder_is_the_commands_own(tmp_path):
    """An existing output folder with a user's file keeps it after a refused run."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code, _, _ = run_cli(["static-opt", "--rate", "1e9", "-o", out])
    assert code == 2 and (out / "keep.txt").read_text() == "mine"
    shutil.rmtree(out)
