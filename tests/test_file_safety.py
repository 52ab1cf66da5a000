"""Reliability: ddff never loses a user's file.

* an output that is one of the command's inputs (same file after symlinks, hard links,
  ``..``) is refused before any work, one line naming both flags, nothing written;
* :func:`ddff._io.write_atomic` refuses directories, FIFOs, sockets and devices, writes
  through symlinks, gives new files ``0o666 & ~umask`` and keeps an old file's mode,
  fsyncs, and an interrupted write leaves the old file (or the new one), never a part;
* inputs that are directories or FIFOs, outputs that cannot be created, ``--rho0`` for
  another sample time and a controller that destabilizes the twin are one-line errors
  naming the flag.
"""

import errno
import json
import os
import shutil
import socket
import stat
from pathlib import Path

import numpy as np
import pytest

import ddff
import ddff._io as dio
from ddff._io import OutputPathError, write_atomic, write_atomic_with
from ddff.cli import main
from ddff.errors import DDFFInputError


# ----------------------------------------------------------------------------- helpers
@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """axis.toml (init), run.csv (simulate --tail 10), fa.json (design): small and fast."""
    d = tmp_path_factory.mktemp("inputs")
    assert main(["init", str(d / "axis.toml")]) == 0
    assert main(["simulate", "--config", str(d / "axis.toml"), "--condition", "C1", "--tail", "10",
                 "--out", str(d / "run.csv")]) == 0
    assert main(["design", "--config", str(d / "axis.toml"), "--data", str(d / "run.csv"), "--condition", "C1",
                 "--out", str(d / "fa.json")]) == 0
    return d


@pytest.fixture
def w(inputs, tmp_path):
    """A fresh copy of the inputs in tmp_path (tests may break them)."""
    for name in ("axis.toml", "run.csv", "fa.json"):
        shutil.copy2(inputs / name, tmp_path / name)
    return tmp_path


def _snapshot(d: Path) -> dict[str, tuple]:
    """Every entry of ``d``: kind, content and mtime (symlinks as their target text)."""
    out = {}
    for p in sorted(d.rglob("*")):
        st = os.lstat(p)
        if stat.S_ISLNK(st.st_mode):
            out[str(p)] = ("link", os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            out[str(p)] = ("file", p.read_bytes(), st.st_mtime_ns, stat.S_IMODE(st.st_mode))
        else:
            out[str(p)] = ("other", stat.S_IFMT(st.st_mode))
    return out


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def _no_work(monkeypatch):
    """Make every reader and simulator fail loudly: a refusal must come before them."""

    def boom(*args, **kwargs):
        raise AssertionError("work was done before the paths were checked")

    import ddff.cli_axis
    import ddff.config
    import ddff.data
    import ddff.fafile
    import ddff.frf
    import ddff.loop

    for mod, name in [
        (ddff.cli_axis, "load_config"),
        (ddff.config, "load_config"),
        (ddff.config, "parse_config"),
        (ddff.data, "load_run"),
        (ddff.fafile, "load_fa"),
        (ddff.frf, "read_frf"),
        (ddff.frf, "measure_frf"),
        (ddff.loop, "simulate_loop"),
    ]:
        monkeypatch.setattr(mod, name, boom)


SIM = ["simulate", "--config", "{w}/axis.toml", "--condition", "C1", "--tail", "10"]
DESIGN = ["design", "--config", "{w}/axis.toml", "--data", "{w}/run.csv", "--condition", "C1"]
IDENT = ["identify", "--config", "{w}/axis.toml", "--frf", "{w}/run.csv"]


# ----------------------------------------------------------------------------- output == input
@pytest.mark.parametrize(
    ("argv", "flags"),
    [
        ([*DESIGN, "--out", "{w}/run.csv"], ("--out", "--data")),
        ([*DESIGN, "--out", "{w}/axis.toml"], ("--out", "--config")),
        ([*DESIGN, "--rho0", "{w}/fa.json", "--out", "{w}/fa.json"], ("--out", "--rho0")),
        (["export", "{w}/fa.json", "--format", "json", "--out", "{w}/fa.json"], ("--out", "FA")),
        ([*SIM, "--out", "{w}/axis.toml"], ("--out", "--config")),
        ([*SIM, "--fa", "{w}/fa.json", "--out", "{w}/fa.json"], ("--out", "--fa")),
        ([*IDENT, "--out", "{w}/axis.toml"], ("--out", "--config")),
        ([*IDENT, "--out", "{w}/run.csv"], ("--out", "--frf")),
        ([*IDENT, "--out", "{w}/new.toml", "--plot", "{w}/axis.toml"], ("--plot", "--config")),
        ([*IDENT, "--out", "{w}/new.toml", "--plot", "{w}/run.csv"], ("--plot", "--frf")),
        ([*IDENT, "--out", "{w}/new.toml", "--plot", "{w}/new.toml"], ("--plot", "--out")),
        (["measure-frf", "--config", "{w}/frf_mot.csv", "--out", "{w}"], ("--out", "--config")),
    ],
)
def test_output_that_is_an_input_is_refused_before_any_work(w, capsys, monkeypatch, argv, flags):
    shutil.copy(w / "axis.toml", w / "frf_mot.csv")  # a config under the name measure-frf writes
    before = _snapshot(w)
    _no_work(monkeypatch)
    assert main([a.format(w=w) for a in argv]) == 2
    line = _one_line_error(capsys)
    assert all(f in line for f in flags) and "same file" in line, line
    assert _snapshot(w) == before


@pytest.mark.parametrize("how", ["symlink", "hardlink", "dotdot", "dotdot-missing-dir", "absolute"])
def test_same_file_by_any_name_is_refused(w, capsys, monkeypatch, how):
    if how == "symlink":
        (w / "alias.csv").symlink_to("run.csv")
        out = w / "alias.csv"
    elif how == "hardlink":
        os.link(w / "run.csv", w / "alias.csv")
        out = w / "alias.csv"
    elif how == "dotdot":
        (w / "sub").mkdir()
        out = w / "sub" / ".." / "run.csv"
    elif how == "dotdot-missing-dir":  # the output path does not exist; it resolves to the input
        out = w / "nodir" / ".." / "run.csv"
    else:
        out = (w / "run.csv").resolve()
    monkeypatch.chdir(w)
    before = _snapshot(w)
    _no_work(monkeypatch)
    assert main(["design", "--config", "axis.toml", "--data", "run.csv", "--condition", "C1", "--out", str(out)]) == 2
    line = _one_line_error(capsys)
    assert "--out" in line and "--data" in line, line
    assert _snapshot(w) == before


def test_symlinked_input_directory_is_seen_through(w, capsys, monkeypatch):
    (w / "linkdir").symlink_to(w, target_is_directory=True)
    before = _snapshot(w)
    _no_work(monkeypatch)
    argv = [*SIM, "--out", str(w / "linkdir" / "axis.toml")]
    assert main([a.format(w=w) for a in argv]) == 2
    assert "--config" in _one_line_error(capsys)
    assert _snapshot(w) == before


# ----------------------------------------------------------------------------- non-regular outputs
def _special(kind: str, path: Path):
    if kind == "fifo":
        os.mkfifo(path)
        return None
    if kind == "socket":
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(str(path))
        return s
    path.mkdir()
    return None


@pytest.mark.parametrize("kind", ["fifo", "socket", "directory"])
def test_write_atomic_refuses_what_is_not_a_regular_file(tmp_path, monkeypatch, kind):
    target = tmp_path / "x"
    keep = _special(kind, target)
    try:
        mode = os.lstat(target).st_mode
        with pytest.raises(OutputPathError, match="cannot write .*x: is a") as info:
            write_atomic(target, "data")
        assert isinstance(info.value, DDFFInputError)
        assert os.lstat(target).st_mode == mode and os.listdir(tmp_path) == ["x"]
        with pytest.raises(OutputPathError):  # and the same through a symlink
            write_atomic_with(tmp_path / "x", lambda fh: fh.write(b"data"))
    finally:
        if keep is not None:
            keep.close()


def test_write_atomic_refuses_a_device_node(monkeypatch):
    def must_not_replace(*args):
        raise AssertionError("os.replace called on a device node")

    monkeypatch.setattr(dio.os, "replace", must_not_replace)
    with pytest.raises(OutputPathError, match="character device"):
        write_atomic("/dev/null", "data")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


@pytest.mark.parametrize("kind", ["fifo", "directory"])
@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        ([*SIM, "--out", "{x}"], "--out"),
        ([*DESIGN, "--out", "{x}"], "--out"),
        (["export", "{w}/fa.json", "--format", "c", "--out", "{x}"], "--out"),
        ([*IDENT, "--out", "{w}/n.toml", "--plot", "{x}"], "--plot"),
        (["init", "{x}", "--force"], "PATH"),
    ],
)
def test_cli_refuses_a_special_output(w, capsys, monkeypatch, kind, argv, flag):
    _special(kind, w / "x")
    before = _snapshot(w)
    _no_work(monkeypatch)
    assert main([a.format(w=w, x=w / "x") for a in argv]) == 2
    line = _one_line_error(capsys)
    assert line.split(": error: ")[1].startswith(f"{flag} {w / 'x'}: is a"), line
    assert _snapshot(w) == before


# ----------------------------------------------------------------------------- symlinks
def test_symlink_is_written_through(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    (b / "real.csv").write_text("old")
    (b / "hop").symlink_to("real.csv")  # a chain: a/link -> ../b/hop -> real.csv
    (a / "link").symlink_to(Path("..") / "b" / "hop")
    assert write_atomic(a / "link", "new") == a / "link"
    assert os.readlink(a / "link") == str(Path("..") / "b" / "hop") and os.readlink(b / "hop") == "real.csv"
    assert (b / "real.csv").read_text() == "new"
    assert sorted(os.listdir(a)) == ["link"] and sorted(os.listdir(b)) == ["hop", "real.csv"]


def test_symlink_temp_file_lives_in_the_target_directory(tmp_path, monkeypatch):
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    (tmp_path / "b" / "t.txt").write_text("old")
    (tmp_path / "a" / "l").symlink_to(tmp_path / "b" / "t.txt")
    seen = []
    real = os.replace
    monkeypatch.setattr(dio.os, "replace", lambda s, d: (seen.append((Path(s).parent, Path(d))), real(s, d)))
    write_atomic(tmp_path / "a" / "l", b"new")
    assert seen == [(tmp_path / "b", tmp_path / "b" / "t.txt")]
    assert (tmp_path / "a" / "l").is_symlink() and (tmp_path / "b" / "t.txt").read_bytes() == b"new"


def test_dangling_symlink(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "ok").symlink_to(tmp_path / "d" / "new.txt")
    write_atomic(tmp_path / "ok", "x")  # its directory exists: the target is created
    assert (tmp_path / "ok").is_symlink() and (tmp_path / "d" / "new.txt").read_text() == "x"
    (tmp_path / "bad").symlink_to(tmp_path / "nodir" / "new.txt")
    with pytest.raises(OutputPathError, match="symlink to .*whose directory does not exist"):
        write_atomic(tmp_path / "bad", "x")
    assert not (tmp_path / "nodir").exists()


def test_symlink_loop_is_a_clear_error(tmp_path):
    (tmp_path / "l1").symlink_to("l2")
    (tmp_path / "l2").symlink_to("l1")
    with pytest.raises(DDFFInputError, match="cannot write"):
        write_atomic(tmp_path / "l1", "x")


def test_cli_writes_through_a_symlink(w, capsys):
    (w / "real").mkdir()
    (w / "out.csv").symlink_to(w / "real" / "run2.csv")
    argv = [a.format(w=w) for a in [*SIM, "--out", "{w}/out.csv"]]
    assert main(argv) == 0
    assert (w / "out.csv").is_symlink() and (w / "real" / "run2.csv").read_bytes().startswith(b"# ddff")


# ----------------------------------------------------------------------------- permissions, fsync
@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002, 0o077])
def test_new_file_gets_0666_less_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        write_atomic(tmp_path / "f", "x")
        write_atomic_with(tmp_path / "g", lambda fh: fh.write(b"x"))
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "f").st_mode) == 0o666 & ~umask
    assert stat.S_IMODE(os.stat(tmp_path / "g").st_mode) == 0o666 & ~umask


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o755, 0o664])
def test_replaced_file_keeps_its_mode(tmp_path, mode):
    f = tmp_path / "f"
    f.write_text("old")
    f.chmod(mode)
    old = os.umask(0o077)
    try:
        write_atomic(f, "new")
    finally:
        os.umask(old)
    assert f.read_text() == "new" and stat.S_IMODE(os.stat(f).st_mode) == mode


def test_fsync_before_rename_then_directory(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append("fsync dir" if stat.S_ISDIR(os.fstat(fd).st_mode) else "fsync file")
        real_fsync(fd)

    monkeypatch.setattr(dio.os, "fsync", fsync)
    monkeypatch.setattr(dio.os, "replace", lambda s, d: (events.append("replace"), real_replace(s, d)))
    write_atomic(tmp_path / "f", "x")
    assert events == ["fsync file", "replace", "fsync dir"]


# ----------------------------------------------------------------------------- interrupted writes
def _half_writer(exc: BaseException):
    """An os.fdopen whose file object writes half of the data, then raises ``exc``."""
    real = os.fdopen

    def fdopen(fd, *args, **kwargs):
        fh = real(fd, *args, **kwargs)

        class Half:
            def __enter__(self):
                return self

            def __exit__(self, *e):
                fh.close()

            def write(self, data):
                fh.write(data[: len(data) // 2])
                fh.flush()
                raise exc

            def __getattr__(self, name):
                return getattr(fh, name)

        return Half()

    return fdopen


@pytest.mark.parametrize(
    "fail",
    [
        "write-oserror",
        "write-keyboardinterrupt",
        "fsync",
        "replace-oserror",
        "replace-keyboardinterrupt",
        "writer-callback",
    ],
)
def test_interrupted_write_leaves_the_old_file_and_no_temp(tmp_path, monkeypatch, fail):
    f = tmp_path / "data.csv"
    f.write_text("old content\n" * 100)
    f.chmod(0o640)
    before = _snapshot(tmp_path)
    new = "new content\n" * 1000
    expected: type[BaseException] = OSError
    if fail == "write-oserror":
        monkeypatch.setattr(dio.os, "fdopen", _half_writer(OSError(errno.ENOSPC, "No space left on device")))
    elif fail == "write-keyboardinterrupt":
        monkeypatch.setattr(dio.os, "fdopen", _half_writer(KeyboardInterrupt()))
        expected = KeyboardInterrupt
    elif fail == "fsync":
        monkeypatch.setattr(dio.os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(errno.EIO, "I/O error")))
    else:
        exc = KeyboardInterrupt() if fail.endswith("keyboardinterrupt") else OSError(errno.EXDEV, "boom")
        expected = type(exc)
        seen = []

        def replace(src, dst):
            seen.append(Path(src).read_text())  # the temp file was complete: only the rename fails
            raise exc

        if fail.startswith("replace"):
            monkeypatch.setattr(dio.os, "replace", replace)
    if fail == "writer-callback":

        def savefig(fh):
            fh.write(b"\x89PNG partial")
            raise RuntimeError("matplotlib failed")

        with pytest.raises(RuntimeError):
            write_atomic_with(f, savefig)
    else:
        with pytest.raises(expected):
            write_atomic(f, new)
        if fail.startswith("replace"):
            assert seen == [new]
    assert _snapshot(tmp_path) == before  # old content, mode, mtime; nothing else in the directory


def test_interrupted_library_writer_keeps_the_old_run(w, monkeypatch):
    from ddff.data import save_run

    before = _snapshot(w)
    monkeypatch.setattr(dio.os, "fdopen", _half_writer(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        save_run(w / "run.csv", {"r": np.zeros(3), "y_mot": np.ones(3)}, dt=20e-6)
    assert _snapshot(w) == before


def test_interrupted_cli_write_is_one_line_and_keeps_the_old_file(w, capsys, monkeypatch):
    (w / "fa.h").write_text("old header\n")
    before = _snapshot(w)

    def replace(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(dio.os, "replace", replace)
    assert main(["export", str(w / "fa.json"), "--format", "c", "--out", str(w / "fa.h")]) == 2
    line = _one_line_error(capsys)
    assert "--out" in line and "No space left on device" in line, line
    assert _snapshot(w) == before


def test_write_frf_and_plots_go_through_write_atomic(tmp_path, monkeypatch):
    """frf.write_frf and the figures use the atomic writer (an interrupted write keeps the old file)."""
    import numpy as np

    from ddff.frf import FRFData, read_frf, write_frf

    f = tmp_path / "frf.csv"
    f.write_text("old")
    calls = []
    real = dio.write_atomic_with
    monkeypatch.setattr(dio, "write_atomic_with", lambda *a, **k: (calls.append(a[0]), real(*a, **k))[1])
    frf = FRFData(freq_hz=np.array([100.0, 200.0]), response=np.array([1 + 1j, 0.5 - 0.2j]))
    write_frf(f, frf)
    assert calls == [f]
    assert np.allclose(read_frf(f).response, frf.response)

    from ddff.plots import _plt, _save

    fig = _plt().figure()
    png = tmp_path / "fig.png"
    png.symlink_to(tmp_path / "real.png")
    _save(fig, png)
    assert png.is_symlink() and (tmp_path / "real.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(os.listdir(tmp_path)) == ["fig.png", "frf.csv", "real.png"]


# ----------------------------------------------------------------------------- outputs that cannot be created
@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        ([*SIM, "--out", "{d}/x.csv"], "--out"),
        ([*DESIGN, "--out", "{d}/x.json"], "--out"),
        (["export", "{w}/fa.json", "--format", "csv", "--out", "{d}/x.csv"], "--out"),
        ([*IDENT, "--out", "{d}/x.toml"], "--out"),
        ([*IDENT, "--out", "{w}/x.toml", "--plot", "{d}/x.png"], "--plot"),
        (["init", "{d}/x.toml"], "PATH"),
    ],
)
@pytest.mark.parametrize("problem", ["missing", "read-only", "is-a-file"])
def test_output_that_cannot_be_created_names_the_flag(w, capsys, monkeypatch, argv, flag, problem):
    d = w / "d"
    if problem == "missing":
        pass
    elif problem == "is-a-file":
        d.write_text("a file, not a directory")
    else:
        d.mkdir()
        if os.geteuid() == 0:  # root writes anywhere: make the probe fail as a read-only directory does

            import ddff._cliutil

            real = ddff._cliutil.tempfile.mkstemp

            def mkstemp(*args, dir=None, **kwargs):
                if Path(dir) == d:
                    raise PermissionError(errno.EACCES, "Permission denied")
                return real(*args, dir=dir, **kwargs)

            monkeypatch.setattr(ddff._cliutil.tempfile, "mkstemp", mkstemp)
        else:
            d.chmod(0o555)
    before = _snapshot(w)
    _no_work(monkeypatch)
    try:
        assert main([a.format(w=w, d=d) for a in argv]) == 2
    finally:
        if d.is_dir():
            d.chmod(0o755)
    line = _one_line_error(capsys)
    assert line.split(": error: ")[1].startswith(f"{flag} {d}/x."), line
    reason = {"missing": "does not exist", "read-only": "Permission denied", "is-a-file": "is not a directory"}[problem]
    assert reason in line, line
    assert _snapshot(w) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only directories")
def test_read_only_directory_without_root(tmp_path):
    """(A read-only file: test_a_file_without_write_bits_is_refused_even_for_root.)"""
    d = tmp_path / "rodir"
    d.mkdir()
    d.chmod(0o555)
    try:
        with pytest.raises(PermissionError):
            write_atomic(d / "x", "new")
        assert os.listdir(d) == []
    finally:
        d.chmod(0o755)


def test_measure_frf_output_that_is_a_file(w, capsys, monkeypatch):
    _no_work(monkeypatch)
    assert main(["measure-frf", "--out", str(w / "run.csv")]) == 2
    assert _one_line_error(capsys).split(": error: ")[1].startswith(f"--out {w / 'run.csv'}: is a file")


def test_write_atomic_missing_directory_is_a_clear_error(tmp_path):
    with pytest.raises(OutputPathError, match="directory .*nodir does not exist"):
        write_atomic(tmp_path / "nodir" / "f.txt", "x")


# ----------------------------------------------------------------------------- inputs
@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["design", "--config", "{w}/axis.toml", "--data", "{x}", "--out", "{w}/o.json"], "--data"),
        (["design", "--config", "{x}", "--data", "{w}/run.csv", "--out", "{w}/o.json"], "--config"),
        ([*DESIGN, "--rho0", "{x}", "--out", "{w}/o.json"], "--rho0"),
        ([*SIM, "--fa", "{x}", "--out", "{w}/o.csv"], "--fa"),
        (["simulate", "--config", "{x}", "--condition", "C1", "--out", "{w}/o.csv"], "--config"),
        (["export", "{x}", "--format", "c", "--out", "{w}/o.h"], "FA"),
        (["identify", "--config", "{w}/axis.toml", "--frf", "{x}", "--out", "{w}/o.toml"], "--frf"),
        (["identify", "--config", "{x}", "--frf", "{w}/run.csv", "--out", "{w}/o.toml"], "--config"),
        (["measure-frf", "--config", "{x}", "--out", "{w}/m"], "--config"),
    ],
)
@pytest.mark.parametrize("kind", ["directory", "fifo", "missing"])
def test_input_that_is_not_a_file(w, capsys, monkeypatch, argv, flag, kind):
    x = w / "x"
    if kind == "directory":
        x.mkdir()
    elif kind == "fifo":
        os.mkfifo(x)  # reading it would block forever
    before = _snapshot(w)
    _no_work(monkeypatch)
    assert main([a.format(w=w, x=x) for a in argv]) == 2
    line = _one_line_error(capsys)
    said = {"directory": "is a directory, expected a file", "fifo": "FIFO", "missing": "not found"}[kind]
    assert line.split(": error: ")[1].startswith(f"{flag} {x}: ") and said in line, line
    assert _snapshot(w) == before


def test_input_symlink_to_a_file_is_fine(w, capsys):
    (w / "cfg-link.toml").symlink_to(w / "axis.toml")
    argv = ["export", str(w / "fa.json"), "--format", "csv", "--out", str(w / "fa.csv")]
    assert main(argv) == 0
    assert main([*argv[:1], str(w / "fa.json"), "--format", "json", "--out", str(w / "fa2.json")]) == 0
    assert json.loads((w / "fa2.json").read_text())["dt_s"] == 20e-6


# ----------------------------------------------------------------------------- --rho0 sample time
def test_rho0_for_another_sample_time_is_refused(w, capsys):
    doc = json.loads((w / "fa.json").read_text())
    doc["dt_s"] = 10e-6
    (w / "fa10.json").write_text(json.dumps(doc))
    before = _snapshot(w)
    argv = [a.format(w=w) for a in [*DESIGN, "--rho0", "{w}/fa10.json", "--out", "{w}/o.json"]]
    assert main(argv) == 2
    line = _one_line_error(capsys)
    assert "--rho0" in line and "1e-05 s" in line and "2e-05 s" in line, line
    assert _snapshot(w) == before
    doc["dt_s"] = 20e-6 * (1 + 1e-12)  # within 1e-9 relative: the same sample time
    (w / "fa10.json").write_text(json.dumps(doc))
    assert main(argv) == 0


# ----------------------------------------------------------------------------- unstable feedback
@pytest.fixture
def unstable(tmp_path):
    cfg = tmp_path / "unstable.toml"
    assert main(["init", str(cfg)]) == 0
    text = cfg.read_text()
    kp = ddff.paper.DEFAULT_PID["kp"]
    old = f"kp = {float(kp)}"
    assert old in text
    cfg.write_text(text.replace(old, f"kp = {20 * float(kp)}", 1))
    return cfg


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--config", "{c}", "--condition", "C1", "--tail", "10", "--out", "{d}/run.csv"],
        ["measure-frf", "--config", "{c}", "--out", "{d}/frf"],
    ],
)
def test_unstable_feedback_is_one_line_naming_the_config(unstable, capsys, argv):
    d = unstable.parent
    capsys.readouterr()
    before = _snapshot(d)
    assert main([a.format(c=unstable, d=d) for a in argv]) == 2
    line = _one_line_error(capsys)
    assert f"--config {unstable}" in line and "[feedback]" in line and "unstable" in line, line
    assert _snapshot(d) == before  # not even the measure-frf directory


# ----------------------------------------------------------------------------- several files
def _second_fsync_fails():
    """os.fsync that fails the second file's flush (a disk full on the second write)."""
    real, calls = os.fsync, []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    return fsync


def test_all_or_none_renames_every_file_or_none(tmp_path, monkeypatch):
    """A write failing midway through a group (the second file's disk full) leaves both
    targets as they were and no temporary file; a complete group replaces both."""
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    b.write_text("old b")
    real = os.fsync
    monkeypatch.setattr(dio.os, "fsync", _second_fsync_fails())
    with pytest.raises(OSError, match="No space"):
        with dio.all_or_none():
            write_atomic(a, "new a")
            write_atomic(b, "new b")
    assert (a.read_text(), b.read_text()) == ("old a", "old b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
    monkeypatch.setattr(dio.os, "fsync", real)
    with dio.all_or_none():
        write_atomic(a, "new a")
        assert a.read_text() == "old a"  # staged: renamed at the end of the block
        write_atomic(b, "new b")
    assert (a.read_text(), b.read_text()) == ("new a", "new b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


def test_identify_and_measure_frf_write_all_their_files_or_none(w, tmp_path, monkeypatch, capsys):
    """With the second file's write failing, measure-frf had replaced
    frf_mot.csv (a new motor FRF beside the old mirror one) and identify its --out config."""
    frf = tmp_path / "frf"
    argv = ["measure-frf", "--config", str(w / "axis.toml"), "--out", str(frf), "--periods", "2",
            "--resolution-hz", "100"]
    assert main(argv) == 0
    ident = ["identify", "--config", str(w / "axis.toml"), "--frf", str(frf / "frf_mot.csv"),
             "--out", str(tmp_path / "id.toml")]
    assert main(ident) == 0
    capsys.readouterr()
    before = _snapshot(tmp_path)
    real_fsync = os.fsync
    monkeypatch.setattr(dio.os, "fsync", _second_fsync_fails())
    assert main([*argv[:-4], "--periods", "3", "--resolution-hz", "100"]) == 2  # other numbers: new content
    monkeypatch.setattr(dio.os, "fsync", _second_fsync_fails())
    assert main(ident) == 2
    monkeypatch.setattr(dio.os, "fsync", real_fsync)
    after = _snapshot(tmp_path)  # kind and content of every file: nothing replaced, nothing left over
    assert {k: v[:2] for k, v in after.items()} == {k: v[:2] for k, v in before.items()}


def test_a_file_without_write_bits_is_refused_even_for_root(tmp_path):
    """docs/checks.md: a read-only output is refused, not replaced -- also for root, whom
    os.access always allows: the permission bits decide."""
    p = tmp_path / "ro.h"
    p.write_text("keep")
    p.chmod(0o444)
    with pytest.raises(OutputPathError, match="read-only file"):
        write_atomic(p, "new")
    assert p.read_text() == "keep"
