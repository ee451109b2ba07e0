"""Convert the velocity tasks' MuJoCo models that MuJoCo 3 refuses into ones it loads, from the originals.

    python tools/convert_models.py            # on the paper's stack (mujoco 2.3.3): rewrites the converted models
    python tools/convert_models.py --check    # exit 1 if the committed files are not what the originals give

gymnasium 0.28.1's hopper.xml and walker2d.xml place their bodies in global coordinates, which MuJoCo 3 no longer
reads, and swimmer.xml sets `<option collision="predefined">`, an attribute MuJoCo 3 removed. As MuJoCo's own
error message advises, each model is loaded in MuJoCo 2.3.3 and written back with `mj_saveLastXML`, which gives
local coordinates. That writer keeps six significant digits, so every pose, size and joint range of the written
file is then set to the compiled model's value in full precision (the i-th <body>, <geom>, <joint>, <site> and
<camera> of the file are the model's i-th). Swimmer's "predefined" collisions with no <pair> mean no contact at all:
the converted file says so with `<flag contact="disable"/>`. The converted models compile in MuJoCo 2.3.3 to the
originals' numbers to within a few units in the last place (tests/test_mends.py), and only the current stack
(Python 3.12 and later, MuJoCo 3) loads them (benchmark/mends.py).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "oprl_cleanrl"))
from benchmark.mends import CONVERTED_MODELS, CONVERTED_MODELS_DIR  # noqa: E402
from benchmark.stacks import on_mujoco_3  # noqa: E402

# element -> (model array prefix, attributes set from the compiled model at full precision)
FULL_PRECISION = {
    "body": ("body", ("pos", "quat")),
    "geom": ("geom", ("pos", "quat", "size")),
    "joint": ("jnt", ("pos", "axis", "range")),
    "site": ("site", ("pos", "quat", "size")),
    "camera": ("cam", ("pos", "quat")),
}


def original_path(name: str) -> str:
    """The model file as gymnasium ships it (the velocity tasks load it by name from gymnasium's assets)."""
    import gymnasium.envs.mujoco

    return os.path.join(os.path.dirname(gymnasium.envs.mujoco.__file__), "assets", name)


def numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)  # repr: the shortest string that reads back as the same double


def convert(name: str) -> str:
    """The converted XML of one of gymnasium's models (needs MuJoCo 2.3.3 or older, which reads the original)."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(original_path(name))
    with tempfile.TemporaryDirectory() as tmp:
        saved = os.path.join(tmp, name)
        mujoco.mj_saveLastXML(saved, model)
        tree = ET.parse(saved)
    worldbody = tree.getroot().find("worldbody")
    for tag, (prefix, attributes) in FULL_PRECISION.items():
        elements = list(worldbody.iter(tag))
        if tag == "body":  # the world body is model body 0 and has no element of its own
            elements = [None, *elements]
        assert len(elements) == getattr(model, f"n{prefix}"), (name, tag)
        for i, element in enumerate(elements):
            if element is None:
                continue
            for attribute in attributes:
                if attribute in element.attrib:  # as many values as the writer gave (a capsule's size has 2)
                    count = len(element.attrib[attribute].split())
                    element.set(attribute, numbers(getattr(model, f"{prefix}_{attribute}")[i][:count]))
    option = tree.getroot().find("option")
    if option is not None and option.attrib.pop("collision", None) == "predefined":
        assert not list(tree.getroot().iter("pair")), f"{name}: predefined collisions with <pair>s"
        ET.SubElement(option, "flag", {"contact": "disable"})  # no <pair>: nothing collides, as before
    ET.indent(tree, space="  ")
    header = f"<!-- {name} of gymnasium 0.28.1 converted for MuJoCo 3 by tools/convert_models.py; do not edit -->\n"
    return header + ET.tostring(tree.getroot(), encoding="unicode") + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="compare with the committed files; write nothing")
    args = parser.parse_args(argv)
    if on_mujoco_3():
        import mujoco

        parser.exit(2, f"convert_models.py: error: needs MuJoCo 2.3.3 (the paper's stack), not {mujoco.__version__}\n")
    stale = []
    for name in CONVERTED_MODELS:
        text, path = convert(name), os.path.join(CONVERTED_MODELS_DIR, name)
        if args.check:
            with open(path) as f:
                if f.read() != text:
                    stale.append(path)
            continue
        tmp = path + ".partial"
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, path)
        print(f"wrote {os.path.relpath(path, ROOT)}")
    if stale:
        print("not what the originals give: " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
