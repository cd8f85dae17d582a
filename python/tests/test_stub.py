"""The type stub says what the package has: `Throw`'s attributes are the keys of
`throwsim throw --json` (and its trajectory), every name of `__all__` is declared, and
`Batch` declares every result column of a batch's CSV."""

import ast
import json

import throwsim
from conftest import REPO, run


def stub_classes() -> tuple[dict, set]:
    tree = ast.parse((REPO / "python" / "throwsim" / "__init__.pyi").read_text())
    classes, names = {}, set()
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names.add(node.name)
            classes[node.name] = {
                n.target.id
                for n in node.body
                if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
            } | {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        elif isinstance(node, ast.FunctionDef):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return classes, names


def test_throws_stub_fields_are_the_json_keys(cli):
    classes, _ = stub_classes()
    keys = set(json.loads(run(cli, "throw", "--json", "--gradient", "--rtol", "1e-4").stdout))
    fields = classes["Throw"] - {"to_dict", "to_pandas", "trajectory"}
    assert fields == keys


def test_every_public_name_is_in_the_stub():
    classes, names = stub_classes()
    assert set(throwsim.__all__) <= names
    assert set(throwsim.RESULT_COLUMNS) <= classes["Batch"]
    for cls in ("Arm", "Throw", "Trajectory", "Batch", "ExperimentRun"):
        public = {m for m in vars(getattr(throwsim, cls)) if not m.startswith("_")}
        assert public <= classes[cls], (cls, public - classes[cls])
