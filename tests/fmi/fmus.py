"""FMUs for the tests: the C heading controller (tests/fmi/c/heading.c) compiled with the system C
compiler against FMPy's FMI 2.0 headers and zipped with a modelDescription.xml, in variants."""

from __future__ import annotations

import shutil
import subprocess
import uuid
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
GUID = str(uuid.uuid5(uuid.NAMESPACE_URL, "cosim/tests/heading"))

# (name, value reference, type, causality, variability, start) in the C source's value references
VARIABLES = [
    ("d", 0, "Real", "input", "continuous", 0.0),
    ("theta_e", 1, "Real", "input", "continuous", 0.0),
    ("goal_distance", 2, "Real", "input", "continuous", 0.0),
    ("max_v", 3, "Real", "parameter", "fixed", 0.5),
    ("max_w", 4, "Real", "parameter", "fixed", 1.0),
    ("v_cmd", 5, "Real", "output", "discrete", None),
    ("w_cmd", 6, "Real", "output", "discrete", None),
    ("k_theta", 7, "Real", "parameter", "fixed", 1.5),
    ("k_d", 8, "Real", "parameter", "fixed", 1.0),
    ("v_frac", 9, "Real", "parameter", "fixed", 0.6),
    ("behaviour", 0, "Integer", "output", "discrete", None),
    ("fail_step", 1, "Integer", "parameter", "fixed", -1),
    ("fail_mode", 2, "Integer", "parameter", "fixed", 0),
]


def compile_heading(out_dir: Path, source: str = "heading") -> Path:
    """heading.so (or source.so from c/source.c and its c/source_stubs.c), built with gcc against the FMI
    headers FMPy ships."""
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    so = out_dir / f"{source}.so"
    sources = [str(p) for p in (HERE / "c" / f"{source}.c", HERE / "c" / f"{source}_stubs.c") if p.is_file()]
    subprocess.run([shutil.which("gcc") or "gcc", "-shared", "-fPIC", "-O2", "-I", str(headers), "-o", str(so),
                    *sources, "-lm"], check=True, capture_output=True, text=True)
    return so


# FMI 3.0: (name, value reference, type, causality) of tests/fmi/c/heading3.c, one reference space
VARIABLES3 = [("d", 0, "Float64", "input"), ("theta_e", 1, "Float64", "input"),
              ("goal_distance", 2, "Float64", "input"), ("max_v", 3, "Float64", "parameter"),
              ("max_w", 4, "Float64", "parameter"), ("v_cmd", 5, "Float64", "output"),
              ("w_cmd", 6, "Float64", "output"), ("behaviour", 10, "Int32", "output")]


def heading3_fmu(path: Path, so: Path) -> Path:
    """The FMI 3.0 co-simulation heading FMU at path."""
    rows = []
    for name, vr, typ, causality in VARIABLES3:
        attrs = {"input": ' start="0"', "parameter": ' variability="fixed" start="1"',
                 "output": ' variability="discrete"'}[causality]
        rows.append(f'    <{typ} name="{name}" valueReference="{vr}" causality="{causality}"{attrs}/>')
    outputs = "".join(f'<Output valueReference="{vr}"/>' for _, vr, _, c in VARIABLES3 if c == "output")
    xml = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="heading3" instantiationToken="{{{GUID}}}"
  generationTool="gcc (cosim tests)" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="heading3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>{outputs}</ModelStructure>
</fmiModelDescription>
"""
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.write(so, "binaries/x86_64-linux/heading3.so")
    return path


def model_description(variables=VARIABLES, starts: dict | None = None, kind: str = "CoSimulation",
                      rename: dict | None = None) -> str:
    starts, rename = starts or {}, rename or {}
    rows, outputs = [], []
    for index, (name, vr, typ, causality, variability, start) in enumerate(variables, start=1):
        start = starts.get(name, start)
        attr = "" if start is None else f' start="{start}"'
        initial = ' initial="exact"' if causality == "output" else ""
        if causality == "output":
            attr, outputs = ' start="0"', [*outputs, index]
        rows.append(f'    <ScalarVariable name="{rename.get(name, name)}" valueReference="{vr}" causality="{causality}"'
                    f' variability="{variability}"{initial}><{typ}{attr}/></ScalarVariable>')
    unknowns = "".join(f'<Unknown index="{i}" dependencies=""/>' for i in outputs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="heading" guid="{{{GUID}}}" generationTool="gcc (cosim tests)"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <{kind} modelIdentifier="heading" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure><Outputs>{unknowns}</Outputs></ModelStructure>
</fmiModelDescription>
"""


def heading_fmu(path: Path, so: Path, xml: str | None = None, binary: bool = True,
                fail: tuple[int, int] | None = None) -> Path:
    """A heading FMU at path: its modelDescription.xml (the standard one unless given) and the binary;
    ``fail`` (step, mode): the step that fails, and how (1 Discard, 2 Error, 3 a NaN output)."""
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", xml or model_description())
        if fail is not None:
            zf.writestr("resources/fail.txt", f"{fail[0]} {fail[1]}\n")
        if binary:
            zf.write(so, "binaries/linux64/heading.so")
    return path
