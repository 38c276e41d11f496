"""The pool takes the largest inputs first; the results do not depend on the order."""

from mcdf.pipeline.executors import largest_first
from mcdf.pipeline.planning import WorkItem


def test_largest_inputs_first_and_equal_sizes_in_plan_order(tmp_path):
    sizes = {"a.png": 10, "b.png": 300, "c.png": 10, "d.png": 50}
    items = []
    for i, (name, size) in enumerate(sizes.items()):
        (tmp_path / name).write_bytes(b"x" * size)
        items.append(WorkItem(i, str(tmp_path / name), name[0], "", ""))
    items.append(WorkItem(4, str(tmp_path / "gone.png"), "gone", "", ""))  # unreadable: last, the item reports it
    assert [item.name for item in largest_first(items)] == ["b", "d", "a", "c", "gone"]
