"""The wheel carries every subpackage, the shaders and the bundled teapot."""
import os
import re

import gbuffer_npr

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_every_subpackage_is_listed_in_pyproject():
    text = open(os.path.join(ROOT, "pyproject.toml")).read()
    line = re.search(r"^packages = \[(.*)\]$", text, re.M).group(1)
    listed = set(re.findall(r'"(gbuffer_npr[\w.]*)"', line))
    pkg_root = os.path.dirname(gbuffer_npr.__file__)
    found = set()
    for d, _, files in os.walk(pkg_root):
        if "__init__.py" in files and "__pycache__" not in d:
            rel = os.path.relpath(d, os.path.dirname(pkg_root)).replace(os.sep, ".")
            found.add(rel)
    missing = found - listed
    assert not missing, f"add to [tool.setuptools] packages in pyproject.toml: {sorted(missing)}"


def test_shaders_and_data_are_package_resources():
    from importlib.resources import files

    shaders = [p.name for p in files("gbuffer_npr.shaders").iterdir()]
    assert any(n.endswith(".frag") for n in shaders) and any(n.endswith(".vert") for n in shaders)
    data = [p.name for p in files("gbuffer_npr.data").iterdir()]
    assert "newell_teapot_schneider1990.txt" in data and "LICENSE-freeglut.txt" in data
