"""tdem.backend: Taichi's start-up settings, and that a kernel error still says where it is."""

import inspect

import pytest
import taichi as ti

import tdem.backend


def test_a_kernel_error_names_the_file_the_line_and_the_source():
    # tdem.backend shortens the source excerpt Taichi formats for every node while it builds a
    # kernel (a start-up cost); the position an error needs must stay in the message
    tdem.backend.init(tdem.backend.current_arch() or "cpu")  # (the suite's arch, conftest --arch)
    value = ti.field(ti.f64, shape=())

    @ti.kernel
    def broken():
        value[None] = not_a_name_here  # noqa: F821

    with pytest.raises(ti.TaichiCompilationError) as err:
        broken()
    message = str(err.value)
    source, first = inspect.getsourcelines(test_a_kernel_error_names_the_file_the_line_and_the_source)
    line = first + next(k for k, text in enumerate(source) if "= not_a_name_here" in text)
    assert f'File "{__file__}", line {line}, in broken' in message
    assert "value[None] = not_a_name_here" in message
    assert 'Name "not_a_name_here" is not defined' in message
