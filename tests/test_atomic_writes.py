"""No writer of the library leaves a half-written file under its final name: every raw write goes to the temporary
path of `smplxlite.io.atomic` (`atomic_path`'s `temporary`, `atomic_folder`'s `staging` or `root`), and everything
else goes through the atomic helpers (`write_text_atomic`, `write_image`, `write_mesh`, `write_summary`, ...)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / "src" / "smplxlite"
# calls that write a file, and which of their arguments (or the receiver, None) is the file
WRITERS = {
    "write_text": None,
    "write_bytes": None,
    "save": 0,  # numpy's np.save(file, array), PIL's image.save(file)
    "savez": 0,
    "savez_compressed": 0,
    "imwrite": 0,
    "savefig": 0,
    "write_triangle_mesh": 0,
    "to_csv": 0,
}
TORCH_SAVE_FILE = 1  # torch.save(object, file)
# names the atomic helpers give to the path a block writes to before it is renamed
ATOMIC_NAMES = ("temporary", "staging", "root")


def raw_writes(tree: ast.AST):
    """(line, the written file's source text) of every call in `tree` that writes a file itself."""
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        if isinstance(node.func, ast.Name) and node.func.id == "open":
            mode = (
                node.args[1] if len(node.args) > 1 else next((k.value for k in node.keywords if k.arg == "mode"), None)
            )
            if isinstance(mode, ast.Constant) and any(flag in str(mode.value) for flag in "wax") and node.args:
                yield node.lineno, ast.unparse(node.args[0])
            continue
        if not isinstance(node.func, ast.Attribute) or node.func.attr not in WRITERS:
            continue
        receiver = ast.unparse(node.func.value)
        if node.func.attr == "to_csv" and not node.args:
            continue  # to_csv() without a file returns the text (for write_text_atomic)
        if node.func.attr == "save" and receiver == "torch":
            target = node.args[TORCH_SAVE_FILE] if len(node.args) > TORCH_SAVE_FILE else None
        elif WRITERS[node.func.attr] is None:
            target = node.func.value
        else:
            target = node.args[0] if node.args else None
        yield node.lineno, ast.unparse(target) if target is not None else "?"


def test_every_raw_write_of_the_library_goes_to_a_temporary_path():
    unsafe = []
    writes = 0
    for path in sorted(SOURCE.rglob("*.py")):
        if path.name == "atomic.py":
            continue  # the helpers themselves
        for line, target in raw_writes(ast.parse(path.read_text())):
            writes += 1
            # the first name of the path expression, inside str(...) or parentheses
            head = re.match(r"\w*", re.sub(r"^(?:str\(|os\.fspath\(|\()+", "", target)).group(0)
            # self.root: the synthetic generator's capture writer keeps atomic_folder's staging root
            if head not in ATOMIC_NAMES and not target.startswith("self.root"):
                unsafe.append(f"{path.relative_to(SOURCE)}:{line}: writes {target}")
    assert writes >= 10  # the check found the writers (images, meshes, arrays, checkpoints, figures)
    assert not unsafe, "\n".join(unsafe)


def test_the_check_sees_a_write_to_a_final_name():
    tree = ast.parse(
        'np.save(out_dir / "offsets.npy", offsets)\nwith atomic_path(p) as temporary:\n    np.save(temporary, x)'
    )
    assert [target for _, target in raw_writes(tree)] == ["out_dir / 'offsets.npy'", "temporary"]
