"""PyBullet's mesh shapes keep references to their vertex lists; without_row_leak gives them back."""

import gc
import sys
import tracemalloc

import pybullet as p
import pytest

from backends.pybullet.leaks import without_row_leak


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def _mesh(rows=60):
    vertices = [[float(i), 0.5 * i, 1.0 + i] for i in range(rows)]
    normals = [[0.0, 0.0, 1.0] for _ in range(rows)]
    uvs = [[0.1 * i, 0.2] for i in range(rows)]
    return vertices, normals, uvs, [0, 1, 2] * (rows // 3)


def test_reference_counts_of_the_lists_and_rows_are_as_before_the_call(client):
    vertices, normals, uvs, indices = _mesh()
    counts = [sys.getrefcount(x) for x in (vertices, normals, uvs, vertices[0], normals[7], uvs[-1])]
    visual = without_row_leak(p.createVisualShape, p.GEOM_MESH, vertices=vertices, indices=indices,
                              normals=normals, uvs=uvs, physicsClientId=client)  # fmt: skip
    assert visual >= 0
    after = [sys.getrefcount(x) for x in (vertices, normals, uvs, vertices[0], normals[7], uvs[-1])]
    assert after == counts
    rows = [[float(i), 1.0, 2.0 * i] for i in range(30)]
    before = sys.getrefcount(rows[3])
    shape = without_row_leak(p.createCollisionShape, p.GEOM_MESH, vertices=rows, indices=[0, 1, 2] * 10,
                             flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client)  # fmt: skip
    after = sys.getrefcount(rows[3])  # outside the assert: pytest's rewriting holds one more
    assert shape >= 0 and after == before


def _growth_per_call(create, client):
    def once():
        vertices, normals, uvs, indices = _mesh(300)
        create(p.createVisualShape, p.GEOM_MESH, vertices=vertices, indices=indices, normals=normals, uvs=uvs,
               physicsClientId=client)  # fmt: skip

    for _ in range(5):
        once()
    gc.collect()
    tracemalloc.start()
    start = tracemalloc.get_traced_memory()[0]
    for _ in range(20):
        once()
    gc.collect()
    grown = tracemalloc.get_traced_memory()[0] - start
    tracemalloc.stop()
    return grown / 20


def test_mesh_shapes_no_longer_keep_their_vertex_data_alive(client):
    leaky = _growth_per_call(lambda create, *a, **k: create(*a, **k), client)
    fixed = _growth_per_call(without_row_leak, client)
    # 300 rows of vertices, normals and uvs: ~100 kB kept per call by PyBullet itself
    assert leaky > 50_000 or leaky < 5_000  # (a PyBullet without the leak would keep nothing)
    assert fixed < 10_000
