"""One policy step of physics and reference controller as a single compiled call without the GIL.

The env's policy step is ``frame_skip`` repetitions of ``mj_step1``, the reference controller
(``mj_subtreeVel`` + its numba kernel), the residual add-and-clip, ``mj_step2``. Written as a
Python loop that is four to five calls per physics step, each taking and dropping the GIL; here
it is one numba function that calls MuJoCo's C functions itself, so that

- a single env pays one dispatch per policy step instead of ~50, and
- threads stepping different envs (:mod:`bipedenv.vector`) overlap for the whole physics loop,
  not only inside each ``mj_step`` half.

MuJoCo is called through its C API by address (the library the Python bindings load, the
``_address`` of each ``MjModel``/``MjData``); an LLVM intrinsic does the call, so the compiled
function holds no process-specific constant and numba can cache it. ``d->time`` is read through
a one-element array view onto the ``mjData`` struct, at an offset found (and checked) at import.

The arithmetic is the Python loop's, call for call: pushes are looked up at the times the
physics steps will have (``time += timestep``, as MuJoCo advances it) before the call, in the
same order, so the random draws are the same. ``tests/test_steploop.py`` holds trajectories to
the Python loop bit for bit.
"""

from __future__ import annotations

import ctypes
import os
import struct

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core.extending import intrinsic

from bipedenv.controllers import numba_cache
from bipedenv.controllers.kernels import KERNEL_CODES, SOURCES, add_clip, robot_step

__all__ = ["AVAILABLE", "CONTACTS_AVAILABLE", "ROBOT_CODES", "StepLoop", "contact_views",
           "time_view"]

# Which kernel the loop calls (controllers.kernels.KERNEL_CODES); 0: none (torque mode without
# the reference).
ROBOT_CODES: dict[str, int] = KERNEL_CODES


def _load_library() -> ctypes.CDLL | None:
    here = os.path.dirname(mujoco.__file__)
    names = sorted(n for n in os.listdir(here) if n.startswith("libmujoco.so"))
    names += sorted(n for n in os.listdir(here) if n.startswith("libmujoco") and n.endswith(
        (".dylib", ".dll")))
    for name in names:
        try:
            return ctypes.CDLL(os.path.join(here, name))
        except OSError:
            continue
    return None


def _address(lib: ctypes.CDLL, name: str) -> int:
    return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value or 0


def _find_time_offset() -> int | None:
    """Byte offset of ``time`` in ``mjData``: the one 8-byte slot that follows two writes."""
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    data = mujoco.MjData(model)
    size = 1 << 20
    found: set[int] | None = None
    for value in (0.123456789012345, 98765.4321012345):
        data.time = value
        raw = ctypes.string_at(data._address, size)
        pattern = struct.pack("d", value)
        hits = {i for i in range(0, size - 8, 8) if raw[i:i + 8] == pattern}
        found = hits if found is None else found & hits
    if found is None or len(found) != 1:
        return None
    return found.pop()


_LIB = _load_library()
_TIME_OFFSET = _find_time_offset() if _LIB is not None else None
AVAILABLE = _LIB is not None and _TIME_OFFSET is not None
if AVAILABLE:
    _MJ_STEP1 = _address(_LIB, "mj_step1")
    _MJ_STEP2 = _address(_LIB, "mj_step2")
    _MJ_SUBTREEVEL = _address(_LIB, "mj_subtreeVel")
    # for the batched env's whole-step kernel (bipedenv.batchstep)
    _MJ_STEP = _address(_LIB, "mj_step")
    _MJ_RNE_POST = _address(_LIB, "mj_rnePostConstraint")
    AVAILABLE = bool(_MJ_STEP1 and _MJ_STEP2 and _MJ_SUBTREEVEL and _MJ_STEP and _MJ_RNE_POST)


def _resting(spheres: int, boxes: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Spheres (one contact each) and boxes (four) sunk into a plane, after mj_forward."""
    bodies = "".join(f"<body pos='{i} 0 0.09'><freejoint/><geom type='sphere' size='0.1'/>"
                     "</body>" for i in range(spheres))
    bodies += "".join(f"<body pos='{i + 5} 0 0.09'><freejoint/><geom type='box' "
                      "size='0.1 0.1 0.1'/></body>" for i in range(boxes))
    model = mujoco.MjModel.from_xml_string(
        f"<mujoco><worldbody><geom type='plane' size='10 1 .1'/>{bodies}</worldbody></mujoco>")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _find_contact_layout() -> tuple[int, int, int, int] | None:
    """Byte offsets of ``ncon`` and of the ``contact`` pointer in ``mjData``, ``sizeof(mjContact)``
    and the offset of ``geom[2]`` in it, found as ``_find_time_offset`` finds ``time``.

    ``ncon``: the one int slot equal to the contact count in mjData of 1, 4 and 5 contacts
    (different island counts) and 0 once every body is lifted (so not ``maxuse_con``). The
    pointer: the slots holding the address of contact 0 (its first field, ``dist``); two do,
    ``arena`` and ``contact`` (contacts are the arena's first block), and ``contact`` is
    declared after ``arena``, so the later one. Both sit in the struct's header, before its
    pointer block ends, a few kB after ``time``."""
    size = (_TIME_OFFSET or 0) + 16384
    ncon_hits: set[int] | None = None
    ptr_hits: set[int] | None = None
    stride = geom = 0

    def slots(data: mujoco.MjData, value: int, width: int) -> set[int]:
        raw = np.frombuffer(ctypes.string_at(data._address, size), dtype=np.uint8)
        view = raw[: size // width * width].view(np.int32 if width == 4 else np.int64)
        return {width * int(i) for i in np.flatnonzero(view == value)}

    for spheres, boxes, expected in ((1, 0, 1), (0, 1, 4), (1, 1, 5)):
        model, data = _resting(spheres, boxes)
        if data.ncon != expected:
            return None
        first = data.contact.dist.__array_interface__["data"][0]
        geom = data.contact.geom.__array_interface__["data"][0] - first
        stride = data.contact.geom.strides[0]
        hits = slots(data, expected, 4)
        ptr = slots(data, first, 8)
        data.qpos[2::7] += 1.0  # every free body's z: off the plane
        mujoco.mj_forward(model, data)
        if data.ncon != 0:
            return None
        hits &= slots(data, 0, 4)
        ncon_hits = hits if ncon_hits is None else ncon_hits & hits
        ptr_hits = ptr if ptr_hits is None else ptr_hits & ptr
    if not ncon_hits or len(ncon_hits) != 1 or not ptr_hits or len(ptr_hits) > 2:
        return None
    return ncon_hits.pop(), max(ptr_hits), int(stride), int(geom)


_CONTACT_LAYOUT = _find_contact_layout() if AVAILABLE else None
# The batched env's kernel reads the contact list itself (bipedenv.batchstep).
CONTACTS_AVAILABLE = AVAILABLE and _CONTACT_LAYOUT is not None


def time_view(data: mujoco.MjData) -> np.ndarray:
    """A float64 array of one element that *is* ``data.time`` (valid while ``data`` lives)."""
    if not AVAILABLE:
        raise RuntimeError("the compiled step loop is not available on this platform")
    cell = (ctypes.c_double * 1).from_address(data._address + _TIME_OFFSET)
    return np.ctypeslib.as_array(cell)


def contact_views(data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, int, int]:
    """``(ncon, contact)``: one-element int32 / int64 arrays that *are* ``data.ncon`` and the
    address of ``data``'s contact list (valid while ``data`` lives), ``sizeof(mjContact)`` and
    the byte offset of its ``geom[2]``: what :func:`load_i32` reads a contact's geoms with."""
    if not CONTACTS_AVAILABLE:
        raise RuntimeError("the contact layout of mjData was not found on this platform")
    ncon_off, ptr_off, stride, geom = _CONTACT_LAYOUT  # type: ignore[misc]
    ncon = np.ctypeslib.as_array((ctypes.c_int32 * 1).from_address(data._address + ncon_off))
    ptr = np.ctypeslib.as_array((ctypes.c_int64 * 1).from_address(data._address + ptr_off))
    return ncon, ptr, stride, geom


def c_function(name: str) -> int:
    """The address of C function ``name`` as this process resolves it (e.g. libm's ``exp``,
    the very one Python's ``math.exp`` calls): 0 if absent."""
    return ctypes.cast(getattr(ctypes.CDLL(None), name, None), ctypes.c_void_p).value or 0


@intrinsic
def load_i32(typingctx, addr):  # type: ignore[no-untyped-def]
    """The int32 at integer address ``addr``."""
    sig = types.int32(types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.load(builder.inttoptr(args[0], ir.IntType(32).as_pointer()))

    return sig, codegen


@intrinsic
def call_d_d(typingctx, fn, x):  # type: ignore[no-untyped-def]
    """``((double (*)(double)) fn)(x)``."""
    sig = types.float64(types.int64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType()])
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1]])

    return sig, codegen


@intrinsic
def call_dd_d(typingctx, fn, x, y):  # type: ignore[no-untyped-def]
    """``((double (*)(double, double)) fn)(x, y)``."""
    sig = types.float64(types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType(), ir.DoubleType()])
        return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1], args[2]])

    return sig, codegen


@intrinsic
def call_md(typingctx, fn, m, d):  # type: ignore[no-untyped-def]
    """``((void (*)(const mjModel*, mjData*)) fn)(m, d)`` from integer addresses."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        fn_addr, m_addr, d_addr = args
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        fn_ptr = builder.inttoptr(fn_addr, fnty.as_pointer())
        builder.call(fn_ptr, [builder.inttoptr(m_addr, ptr), builder.inttoptr(d_addr, ptr)])
        return context.get_dummy_value()

    return sig, codegen


# _loop compiles the kernels into its own cached code: key that cache on their sources too.
numba_cache.depends_on(__file__, *SOURCES)


@njit(cache=True, nogil=True)
def _loop(fns: np.ndarray, m: int, d: int, nstep: int, robot: int, residual: bool,
          time: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
          site_xpos: np.ndarray, xanchor: np.ndarray, xaxis: np.ndarray,
          subtree_com: np.ndarray, subtree_linvel: np.ndarray, chain: np.ndarray,
          ctrlrange: np.ndarray, p: np.ndarray, iv: np.ndarray, fv: np.ndarray,
          geo: np.ndarray, log: np.ndarray, ref: np.ndarray,
          offset: np.ndarray, lo: np.ndarray, hi: np.ndarray, applied: np.ndarray,
          ctrl: np.ndarray, xfrc: np.ndarray, push_bodies: np.ndarray,
          push_xfrc: np.ndarray) -> None:
    """``nstep`` physics steps: [pushes], mj_step1, [controller], [residual], mj_step2.

    ``fns`` = addresses of (mj_step1, mj_step2, mj_subtreeVel); ``push_xfrc[k, b]`` the (fx, fz)
    on body ``push_bodies[b]`` at step ``k`` (no rows: no pushes)."""
    pushes = push_xfrc.shape[0] > 0
    for k in range(nstep):
        if pushes:
            for b in range(push_bodies.size):
                row = push_bodies[b]
                for c in range(6):
                    xfrc[row, c] = 0.0
                xfrc[row, 0] += push_xfrc[k, b, 0]
                xfrc[row, 2] += push_xfrc[k, b, 1]
        call_md(fns[0], m, d)
        if robot != 0:
            call_md(fns[2], m, d)
            robot_step(robot, time[0], qpos, qvel, sensordata, site_xpos, xanchor, xaxis,
                       subtree_com, subtree_linvel, chain, ctrlrange, p, iv, fv, geo, log, ref)
        if residual:
            add_clip(ref, offset, lo, hi, applied[k], ctrl)
        call_md(fns[1], m, d)


_NO_PUSH = np.zeros((0, 0, 2))
_NO_BODY = np.zeros(0, dtype=np.int64)
_EMPTY = np.zeros(0)
_EMPTY_INT = np.zeros(0, dtype=np.int64)
_EMPTY_CHAIN = np.zeros((0, 0, 0), dtype=np.int64)


class StepLoop:
    """The compiled policy-step loop of one env: its robot's kernel (``with_controller``: the
    reference runs in the loop) and whether the residual is applied.

    ``run`` takes the model, data and fast controller at each call and re-binds its cached
    views when the data or the controller's views change (copies, unpickling), so a copied env
    never steps through a stale address."""

    def __init__(self, robot: str, with_controller: bool, residual: bool) -> None:
        if not AVAILABLE:
            raise RuntimeError("the compiled step loop is not available on this platform")
        if residual and not with_controller:
            raise ValueError("the residual needs the reference controller in the loop")
        self._robot = ROBOT_CODES[robot] if with_controller else 0
        self._residual = bool(residual)
        self._fns = np.array([_MJ_STEP1, _MJ_STEP2, _MJ_SUBTREEVEL], dtype=np.int64)
        self._bound: tuple[object, object] | None = None
        self._args: tuple = ()

    def _bind(self, data: mujoco.MjData, controller: object | None) -> None:
        if controller is not None:
            if controller._data is not data:  # type: ignore[attr-defined]
                controller._bind(data)  # type: ignore[attr-defined]
            kernel_args = controller._args[:-1]  # type: ignore[attr-defined]
            ref = controller.ctrl  # type: ignore[attr-defined]
        else:
            kernel_args = (_EMPTY, _EMPTY, _EMPTY, _EMPTY, _EMPTY, _EMPTY, _EMPTY, _EMPTY,
                           _EMPTY_CHAIN, _EMPTY, _EMPTY, _EMPTY_INT, _EMPTY, _EMPTY, _EMPTY)
            ref = _EMPTY
        self._args = (time_view(data), *kernel_args, ref, data.ctrl, data.xfrc_applied)
        self._bound = (data, controller)

    def run(self, model: mujoco.MjModel, data: mujoco.MjData, controller: object | None,
            nstep: int, offset: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            applied: np.ndarray, push_bodies: np.ndarray = _NO_BODY,
            push_xfrc: np.ndarray = _NO_PUSH) -> None:
        """``nstep`` physics steps (GIL released for all of them). ``controller``: the fast
        reference controller (None without the reference)."""
        if controller is not None and self._robot == 0:
            raise ValueError("this loop was built without the controller")
        bound = self._bound
        if (bound is None or bound[0] is not data or bound[1] is not controller
                or (controller is not None
                    and controller._data is not data)):  # type: ignore[attr-defined]
            self._bind(data, controller)
        a = self._args
        _loop(self._fns, model._address, data._address, nstep, self._robot, self._residual,
              *a[:-2], offset, lo, hi, applied, a[-2], a[-1], push_bodies, push_xfrc)
        if controller is not None:
            controller._dirty = True  # type: ignore[attr-defined]

    def __getstate__(self) -> dict:
        # Views and addresses belong to this process's MjData: a copy binds on its first run.
        return {**self.__dict__, "_bound": None, "_args": ()}
