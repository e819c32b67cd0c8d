/* One output of a numpy bit generator, called directly: the compiled build's way for
 * ubot_env.random_draws to take the links' and the camera's draws.
 *
 * A numpy BitGenerator hands C code its functions in a capsule (``bit_generator.capsule``,
 * named "BitGenerator", holding the ``bitgen_t`` of numpy/random/bitgen.h). Its cffi
 * interface makes the same calls through libffi, about 300 ns each from compiled code, where
 * the draw itself is a few nanoseconds; these take about 30. What is drawn, and how many
 * outputs each draw takes, stays in random_draws.py (numpy's rules, written once there):
 * this file only makes the calls. ubot_compiled.build compiles it beside the mypyc modules;
 * without the build, random_draws uses the cffi interface and draws the same numbers.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <numpy/random/bitgen.h>

static bitgen_t *bitgen_of(PyObject *capsule) {
    return (bitgen_t *)PyCapsule_GetPointer(capsule, "BitGenerator");
}

static PyObject *next_uint32(PyObject *module, PyObject *capsule) {
    bitgen_t *bitgen = bitgen_of(capsule);
    if (bitgen == NULL) {
        return NULL; /* not a bit generator's capsule: PyCapsule_GetPointer said why */
    }
    return PyLong_FromUnsignedLong(bitgen->next_uint32(bitgen->state));
}

static PyObject *next_double(PyObject *module, PyObject *capsule) {
    bitgen_t *bitgen = bitgen_of(capsule);
    if (bitgen == NULL) {
        return NULL;
    }
    return PyFloat_FromDouble(bitgen->next_double(bitgen->state));
}

static PyMethodDef methods[] = {
    {"next_uint32", next_uint32, METH_O,
     "next_uint32(capsule) -> int: the bit generator's next 32-bit output (its next_uint32)."},
    {"next_double", next_double, METH_O,
     "next_double(capsule) -> float: its next double in [0, 1) (its next_double)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "bitgen_calls",
    "Direct calls of a numpy bit generator's next_uint32 and next_double (the compiled "
    "build's; see ubot_env/bitgen_calls.c).",
    -1, methods,
};

PyMODINIT_FUNC PyInit_bitgen_calls(void) { return PyModule_Create(&module); }
