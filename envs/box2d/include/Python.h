// A stand-in for Python's header, for pybox2d's copy of Box2D built outside Python.
//
// pybox2d's b2Settings.h reports a failed b2Assert through Python's error API before it throws.
// Outside Python there is nobody to catch it, so the walker's shim reports the failed condition
// and aborts instead (see walker.cpp): a broken invariant of the simulation is a bug, never input.
#pragma once

extern "C" void iterdiayn_box2d_assert_failed(const char* condition);

#define PyErr_SetString(kind, condition) iterdiayn_box2d_assert_failed(condition)
