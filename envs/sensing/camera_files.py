"""OCamCalib's C export (``calib_results.txt``), read and written as plain numbers."""

from __future__ import annotations

from pathlib import Path


def read_calib_results(path: Path) -> list[list[float]]:
    """The five data lines (ss, invpol, 0-based centre, affine, size) as numbers, checked;
    ValueError naming the file and the malformed line."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read calibration file ({exc})") from exc
    rows = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    names = ["ss (direct polynomial)", "invpol (inverse polynomial)", "centre (row col)",
             "affine (c d e)", "image size (height width)"]
    if len(rows) < 5:
        raise ValueError(f"{path}: malformed calib_results.txt: expected 5 data lines "
                         f"({', '.join(names)}), found {len(rows)}")
    try:
        vals = [[float(t) for t in r.split()] for r in rows[:5]]
    except ValueError as exc:
        raise ValueError(f"{path}: malformed calib_results.txt: non-numeric value ({exc})") from exc
    ss_line, inv_line, centre, affine, size = vals
    for name, line, want in [(names[0], ss_line, None), (names[1], inv_line, None),
                             (names[2], centre, 2), (names[3], affine, 3), (names[4], size, 2)]:
        if want is None:
            if not line or int(line[0]) != len(line) - 1 or line[0] < 1:
                raise ValueError(f"{path}: malformed {name} line: its first number must count "
                                 f"the coefficients that follow, got {line}")
        elif len(line) < want:
            raise ValueError(f"{path}: malformed {name} line: expected {want} numbers, got {line}")
    return vals


def calib_results_text(ss, invpol, centre, affine, height: int, width: int) -> str:
    """The toolbox's C export format (readable by its ``get_ocam_model``)."""
    def fmt(values):
        return " ".join(f"{v:.17g}" for v in values)
    text = (
        "#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB). "
        "These are used by cam2world\n\n"
        f"{len(ss)} {fmt(ss)} \n\n"
        "#polynomial coefficients for the inverse mapping function (ocam_model.invpol in MATLAB). "
        "These are used by world2cam\n\n"
        f"{len(invpol)} {fmt(invpol)} \n\n"
        '#center: "row" and "column", starting from 0 (C convention)\n\n'
        f"{centre[0]:.17g} {centre[1]:.17g}\n\n"
        '#affine parameters "c", "d", "e"\n\n'
        f"{fmt(affine)}\n\n"
        '#image size: "height" and "width"\n\n'
        f"{height} {width}\n"
    )
    return text
