"""Trajectory .npz files are checked from their zip directory and .npy headers before any array is read
(issue 22): an archive that inflates far beyond its size, a header that promises more than its member holds,
an array over the memory budget, text where numbers belong and a file that is not a zip are one-line errors
naming the file and the member, and nothing large is allocated on the way."""

from __future__ import annotations

import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

import mag
from mag import budget
from mag.exceptions import BudgetError, InputFileError

K = 20
T = np.linspace(0.0, 1.0, K)
POSES = np.tile(np.eye(4), (K, 1, 1))
POSES[:, 0, 3] = np.linspace(0.3, 0.5, K)


def _write_member(zf: zipfile.ZipFile, name: str, header_shape: tuple[int, ...], data_bytes: int) -> None:
    """A ``name.npy`` member whose header says float64 ``header_shape`` and whose data is ``data_bytes``
    zero bytes, streamed (never held whole)."""
    with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": header_shape})
        chunk = bytes(2**20)
        left = data_bytes
        while left > 0:
            fh.write(chunk[:min(left, len(chunk))])
            left -= len(chunk)


def _npz(path: Path, **members: np.ndarray) -> Path:
    np.savez_compressed(path, **members)
    return path


def _peak_bytes(call) -> tuple[int, BaseException | None]:
    """Peak of the memory traced (numpy's allocations included) while ``call()`` runs, and what it raised."""
    tracemalloc.start()
    try:
        call()
        raised = None
    except BaseException as exc:  # noqa: BLE001 - returned to the test, which checks it
        raised = exc
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return peak, raised


def test_an_inflating_member_is_refused_before_it_is_read(tmp_path):
    """A 0.1 MB archive whose ``t`` inflates to 95 MiB: refused from its header, naming file and member,
    with less than 8 MiB allocated (reading it would take the 95 MiB and more)."""
    path = tmp_path / "bomb.npz"
    n = 12_500_000  # 100 MB of float64 zeros
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        _write_member(zf, "t", (n,), 8 * n)
        _write_member(zf, "poses", (K, 7), 8 * K * 7)
    assert path.stat().st_size < 2**20
    peak, raised = _peak_bytes(lambda: mag.load_task(path))
    assert isinstance(raised, InputFileError), raised
    assert str(raised) == (f"{path}: t: 95.4 MiB once decompressed; expected the arrays of an input file to be "
                           "at most 64.0 MiB decompressed")
    assert peak < 8 * 2**20


def test_a_header_promising_more_than_its_member_holds_is_refused_without_allocating(tmp_path):
    """The issue's case: a header saying 400 million samples (3.2 GB) over 80 bytes of data is refused from
    the header; numpy would allocate the whole array before finding the data short."""
    path = tmp_path / "liar.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        _write_member(zf, "t", (400_000_000,), 80)
        _write_member(zf, "poses", (K, 7), 8 * K * 7)
    peak, raised = _peak_bytes(lambda: mag.load_task(path))
    assert isinstance(raised, InputFileError), raised
    assert str(raised).startswith(f"{path}: t: its header says shape (400000000,) of float64 (3200000000 bytes) "
                                  "but it holds 80; expected a complete array")
    assert peak < 8 * 2**20


def test_arrays_over_the_memory_budget_name_the_knob_and_the_member(tmp_path):
    """A valid trajectory of 20 000 samples (2.6 MB of poses) under a 1 MiB budget: a BudgetError naming
    --max-memory and the largest member, before reading; the same file loads under the default budget."""
    k = 20_000
    poses = np.tile(np.eye(4), (k, 1, 1))
    poses[:, 0, 3] = np.linspace(0.3, 0.5, k)
    path = _npz(tmp_path / "long.npz", t=np.linspace(0.0, 10.0, k), poses=poses)
    with budget.memory_limit("1M"), pytest.raises(BudgetError) as info:
        mag.load_task(path)
    message = str(info.value)
    assert message.startswith(f"{path}: reading array 'poses' (2.4 MiB decompressed) would need about")
    assert "--max-memory" in message and "\n" not in message
    assert mag.load_task(path).samples == k


@pytest.mark.parametrize("member,value,needle", [
    ("gravity", np.array("abc"), "gravity: dtype <U3; expected numbers"),
    ("gravity", np.array(["0", "0", "-9.81"]), "gravity: dtype <U5; expected numbers"),
    ("t", T + 0j, "t: dtype complex128; expected numbers"),
    ("space", np.array([1, 2]), "space: dtype int64; expected text"),
    ("space", np.array(["planar", "spatial"]), "space: shape (2,); expected one text 'spatial' or 'planar'"),
])
def test_arrays_of_the_wrong_kind_are_input_errors(tmp_path, member, value, needle):
    """Text where numbers belong (string gravity: a bare ValueError before), complex times (silently cast
    before) and a space that is not one text: one-line InputFileErrors naming the member."""
    arrays = {"t": T, "poses": POSES, member: value}
    path = _npz(tmp_path / "x.npz", **arrays)
    with pytest.raises(InputFileError) as info:
        mag.load_task(path)
    assert str(info.value) == f"{path}: {needle}"


def test_a_bytes_space_is_read_as_text(tmp_path):
    """``space=np.bytes_(b"planar")`` (numpy's bytes text) is read as the text it holds."""
    planar = POSES.copy()
    path = _npz(tmp_path / "p.npz", t=T, poses=planar, space=np.array(b"planar"))
    assert mag.load_task(path).space is mag.TaskSpace.PLANAR


def test_a_file_that_is_not_a_zip_is_an_input_error(tmp_path):
    """A plain .npy renamed .npz (np.load returns an array, not an archive: a TypeError before)."""
    path = tmp_path / "plain.npz"
    with path.open("wb") as fh:
        np.save(fh, T)
    with pytest.raises(InputFileError, match=r"plain\.npz: cannot read as \.npz"):
        mag.load_task(path)


def test_unknown_members_are_refused_from_the_directory(tmp_path):
    """An unknown member is refused from the zip directory, before its (here 95 MiB) content is read."""
    path = tmp_path / "extra.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        _write_member(zf, "t", (K,), 8 * K)
        _write_member(zf, "poses", (K, 7), 8 * K * 7)
        _write_member(zf, "junk", (12_500_000,), 100_000_000)
    peak, raised = _peak_bytes(lambda: mag.load_task(path))
    assert isinstance(raised, InputFileError)
    assert str(raised) == (f"{path}: unknown arrays junk; expected accels, gravity, poses, space, t, twists")
    assert peak < 8 * 2**20


def test_a_valid_npz_still_loads(tmp_path):
    """The checks accept an ordinary trajectory with every optional array."""
    path = _npz(tmp_path / "ok.npz", t=T, poses=POSES, twists=np.zeros((K, 6)), accels=np.zeros((K, 6)),
                gravity=np.array([0.0, 0.0, -9.81]), space=np.array("spatial"))
    task = mag.load_task(path)
    assert task.samples == K and task.space is mag.TaskSpace.SPATIAL
    np.testing.assert_allclose(task.gravity, [0.0, 0.0, -9.81])
