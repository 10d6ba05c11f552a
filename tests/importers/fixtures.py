"""Machine and DIC exports rebuilt byte for byte from their described structure.

For layouts whose public samples carry no licence (MTS TestSuite in
taekwon101/ym-extract, Instron Bluehill in AS627/Uniaxial-Tensile-Test,
DVLevine/CarbonFiberData, lukaszrychlowski/tensile) and for layouts with
no public sample (MTS 793 .dat, testXpert, GOM point table, Italian and
German Bluehill), the structure is reproduced — encoding, BOM, line ends,
separators, quoting, preamble shape, names/units rows — with numbers of a
known curve: ``u = RATE·t`` mm, ``F = STIFF·u`` N, so every test can check
the converted values exactly.
"""

from __future__ import annotations

import numpy as np

RATE = 0.1  # mm/s
STIFF = 3.0  # N/mm
N = 60
T = np.arange(N) * 0.5  # s
U = RATE * T
F = STIFF * U + 0.01


def _rows(fmt, sep: str, decimal: str = ".", quote: bool = False, lead: str = "") -> list[str]:
    out = []
    for t, u, f in zip(T, U, F):
        cells = [fmt(t), fmt(u), fmt(f)]
        if decimal == ",":
            cells = [c.replace(".", ",") for c in cells]
        if quote:
            cells = [f'"{c}"' for c in cells]
        out.append(lead + sep.join(cells))
    return out


def mts_testsuite(sep: str = "\t", decimal: str = ".") -> bytes:
    """TestSuite ``DAQ- ... (Timed).txt``: BOM, CRLF, Key: value, names with trailing spaces."""
    lines = [
        "File Path: C:\\Users\\lab\\Desktop\\run 01-10-22 14 05 58 PM\\"
        "DAQ- Crosshead, … - (Timed).txt   ",
        "Test: MTS EM Tension (Simplified) with Video Extensometer lab 5 ",
        "Test Run: specimen_3.01",
        "Date: 1/10/2022 12:52:17 PM",
        "",
        "",
        sep.join(["Crosshead ", "Load ", "Time ", "Strain 1 ", "Video Time "]),
        sep.join(["mm", "N", "sec", "mm/mm", "sec"]),
    ]
    for t, u, f in zip(T, U, F):
        cells = [f"{u:.15g}", f"{f:.15g}", f"{t:.15g}", f"{u / 25:.6E}", f"{t + 8.1:.12g}"]
        if decimal == ",":
            cells = [c.replace(".", ",") for c in cells]
        lines.append(sep.join(cells))
    return b"\xef\xbb\xbf" + ("\r\n".join(lines) + "\r\n").encode("utf-8")


def mts_793(block: int = 1024, n: int = 2500) -> bytes:
    """MTS 793 ``.dat``: names and units rows again before every ``block`` data rows."""
    t = np.arange(n) * 0.01
    head = ["Time\tAxial Force\tAxial Displacement", "Sec\tkN\tmm"]
    lines = ["Data Acquisition 1: Timed", "Station: tensile.cfg", ""]
    for k in range(n):
        if k % block == 0:
            lines += head
        lines.append(f"{t[k]:.5f}\t{STIFF * RATE * t[k] / 1000:.8f}\t{RATE * t[k]:.6f}")
    return ("\r\n".join(lines) + "\r\n").encode("ascii")


def bluehill2() -> bytes:
    """Bluehill 2 ``Specimen_RawData_1.csv``: ``key,"value"`` / ``key,value,unit`` preamble."""
    lines = [
        'Course,"AE 321"',
        'Type of Test,"Tensile - Round"',
        "Crosshead Rate,6.00,mm/min",
        "Start Date,10/8/2015 10:54 AM",
        'Material,"7075 Aluminum"',
        'Heat treatment,""',
        "Diameter,6.97,mm",
        f"Maximum Load,{F.max():.4g},N",
        f"Tensile strain at Maximum Load,{U.max() / 25:.4g},mm/mm",
        "",
        "Time,Extension,Load,Strain 1",
        "(sec),(mm),(N),(mm/mm)",
    ]
    lines += [f"{t:.2f},{u:.2f},{f:.4g},{u / 25:.4g}" for t, u, f in zip(T, U, F)]
    return ("\r\n".join(lines) + "\r\n").encode("ascii")


def bluehill3(force_unit: str = "N", thousands: bool = False) -> bytes:
    """Bluehill 3 / Universal: ``Section : key,"value",unit``, quoted numbers."""
    scale = 1e-3 if force_unit == "kN" else 1.0
    lines = [
        'Break (Cursor) : Flexure stress at Break (Cursor),"668.99896",MPa',
        "Modulus (Automatic Young's) : Modulus (Automatic Young's),\"29577.21303\",MPa",
        'Specimen properties : Support span,"125.00000",mm',
        'Specimen properties : Specimen label,"1A"',
        "",
        "Time,Extension,Load,Flexure stress",
        f"(s),(mm),({force_unit}),(MPa)",
    ]
    for t, u, f in zip(T, U, F):
        fv = f * scale * (1000 if thousands else 1)
        fs = f"{fv:,.5f}" if thousands else f"{fv:.5f}"
        lines.append(f'"{t:.5f}","{u:.5f}","{fs}","-----"')
    return ("\r\n".join(lines) + "\r\n").encode("ascii")


def bluehill_polish() -> bytes:
    """Polish Bluehill: Windows-1250, semicolons, decimal commas, quoted numbers."""
    lines = [
        'Test : Tempo 1;"6,00000";mm/min',
        'Właściwości próbki : Etykietka próbki;"13.01_seg9_#1"',
        'Właściwości próbki : Długość;"25,00000";mm',
        'Odkształcenie : Odkształcenie 1 długość pomiarowa;"10,00000";mm',
        "",
        "Godzina;Przemieszczenie;Obciążenie;Odkształcenie 1",
        "(s);(mm);(N);(mm/mm)",
    ]
    lines += [
        f'"{t:.5f}";"{u:.5f}";"{f:.5f}";"{u / 25:.5f}"'.replace(".", ",")
        for t, u, f in zip(T, U, F)
    ]
    return ("\r\n".join(lines) + "\r\n").encode("cp1250")


def bluehill_localised(lang: str) -> bytes:
    """Italian or German Bluehill: Windows-1252/Latin-1, semicolons, decimal commas, kN."""
    names = {
        "it": ('Proprietà provino : Larghezza;"12,80000";mm', "Tempo;Corsa traversa;Carico"),
        "de": ('Prüfung : Prüfgeschwindigkeit;"6,00000";mm/min', "Zeit;Traversenweg;Kraft"),
    }[lang]
    lines = [names[0], "", names[1], "(s);(mm);(kN)"]
    lines += [f'"{t:.5f}";"{u:.5f}";"{f / 1000:.7f}"'.replace(".", ",") for t, u, f in zip(T, U, F)]
    return ("\r\n".join(lines) + "\r\n").encode("latin-1")


def testxpert(brackets: bool = False) -> bytes:
    """testXpert CSV: Latin-1, semicolons, decimal commas inside e-notation, German names."""
    pre = ["Prüfprogramm:;Zugversuch EN ISO 527", "Prüfer:;Müller", "Probe:;1", ""]
    if brackets:
        head = ["Prüfzeit [s];Standardkraft [kN];Traversenweg absolut [mm];Dehnung [%]"]
        conv = 1e-3
    else:
        head = ["Prüfzeit;Standardkraft;Traversenweg absolut;Dehnung", "s;N;mm;%"]
        conv = 1.0
    rows = [
        f"{t:.6E};{f * conv:.6E};{u:.6E};{u / 25 * 100:.6E}".replace(".", ",")
        for t, u, f in zip(T, U, F)
    ]
    return ("\r\n".join(pre + head + rows) + "\r\n").encode("latin-1")


def generic() -> bytes:
    """A plain delimited file no layout knows: needs a column map."""
    lines = ["zeit_ms|weg|kraft_kn"]
    lines += [f"{t * 1000:.1f}|{u:.4f}|{f / 1000:.7f}" for t, u, f in zip(T, U, F)]
    return ("\n".join(lines) + "\n").encode("ascii")


def gom_point_table(current: bool) -> tuple[bytes, np.ndarray, np.ndarray]:
    """GOM point table ``Stage; ID; X; Y; dX; dY`` (Latin-1); returns bytes, ref, disp."""
    ref = np.array([[0.0, 0.0], [17.0, 0.0], [0.0, 17.0], [17.0, 17.0]])
    disp = np.array([[[0, 0]] * 4, [[0, 0], [0.5, 0.0], [0, 0], [0.5, 0.1]]], float)
    lines = ["# GOM Correlate: Punktkomponente", "Stage;ID;X [mm];Y [mm];dX [mm];dY [mm]"]
    for s in range(2):
        for i in range(4):
            xy = ref[i] + disp[s, i] if current else ref[i]
            cells = [str(s), str(i + 1), *(f"{v:.4f}" for v in (*xy, *disp[s, i]))]
            lines.append(";".join(c.replace(".", ",") for c in cells))
    return ("\r\n".join(lines) + "\r\n").encode("latin-1"), ref, disp
