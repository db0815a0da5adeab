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


def test_a_field_keeps_the_innermost_frames_of_where_it_was_declared():
    # tdem.backend cuts the stack Taichi formats for every field it declares (for its messages
    # about that field) to the innermost frames: the declaring line is among them, the deep rest is not
    import textwrap

    from taichi.lang import impl, kernel_impl, util

    tdem.backend.init(tdem.backend.current_arch() or "cpu")

    def deep(n):
        return deep(n - 1) if n else impl.get_traceback(stacklevel=1)

    where, whole = deep(40), util.get_traceback(stacklevel=1)  # (util's own: the whole stack)
    # a frame is two lines (a repeated one is folded into one line)
    assert f'File "{__file__}"' in where and len(where.splitlines()) <= 2 * tdem.backend.DECLARATION_FRAMES
    assert len(whole.splitlines()) > 2 * tdem.backend.DECLARATION_FRAMES  # (pytest's frames below)
    # and a kernel's source lines come out of Taichi's textwrap as textwrap fills them
    for line in ["    x = 1  # a comment\n", "\tfor i in range(n):\n", "        a  =  b   +  c\n", ""]:
        assert kernel_impl.textwrap.fill(line, tabsize=4, width=9999) == textwrap.fill(line, tabsize=4, width=9999)
