// The Python extension module `starcal`: the pipeline from Python, on numpy arrays, over the same
// libraries and the same per-frame path as the CLI (docs/python.md). The functions live in
// camera.cpp, frames.cpp and calibration.cpp; numpy conversions in arrays.cpp.
#include "bindings.hpp"
#include "starcal/error.hpp"

#ifndef STARCAL_VERSION
#define STARCAL_VERSION "unknown"  // python/CMakeLists.txt defines the project's version
#endif

namespace starcal::python {

// starcal's errors as Python's: bad input and usage mistakes are ValueError with the CLI's
// message (exit codes 3 and 2 there), data that determine no answer NoSolutionError (a
// RuntimeError; exit 4), anything else RuntimeError (exit 1). Local to this module, so other
// pybind11 modules keep their own translation.
void bindErrors(py::module_& module) {
  py::register_local_exception_translator([](std::exception_ptr failure) {
    try {
      if (failure) std::rethrow_exception(failure);
    } catch (const py::error_already_set&) {
      throw;  // a Python error already: pybind11 restores it
    } catch (const py::builtin_exception&) {
      throw;  // TypeError and the like, raised by the bindings on purpose
    } catch (const NoSolutionError&) {
      throw;  // its own translator
    } catch (const InputError& error) {
      PyErr_SetString(PyExc_ValueError, error.what());
    } catch (const UsageError& error) {
      PyErr_SetString(PyExc_ValueError, error.what());
    } catch (const std::bad_alloc&) {
      throw;  // MemoryError
    } catch (const std::exception& error) {
      PyErr_SetString(PyExc_RuntimeError, error.what());
    }
  });
  // Registered after the translator above, so tried before it.
  auto& no_solution = py::register_local_exception<NoSolutionError>(module, "NoSolutionError", PyExc_RuntimeError);
  no_solution.attr("__doc__") =
      "The data are valid but do not determine an answer (too few stars or pairs, degenerate geometry): "
      "the CLI's exit code 4. A RuntimeError.";
}

}  // namespace starcal::python

PYBIND11_MODULE(starcal, module) {
  namespace python = starcal::python;
  module.doc() = R"doc(
starcal: star-sensor camera calibration from night-sky frames, from Python.

The same libraries and the same per-frame path as the ``starcal`` command line, so the same
frame and camera give the same spots, identification and calibration, to the bit:

- Camera.from_fov / Camera.from_focal / Camera.load: the camera, as --fov-deg, --focal-mm/--pitch-mm, --sensor
- load_image(path): a frame's pixels as the CLI reads them
- detect(image, camera=None): spots (structured array)
- identify(spots, camera), solve(image, camera): a Solution (attitude, matches, WCS header, JSON)
- calibrate(solutions): a Calibration (focal length, principal point, distortion, quality)
- render(camera, ra_deg, dec_deg, roll_deg, seed): a rendered frame and its truth
- Sky(site=..., time=...): frames' time and place (sky= to solve, identify, render): the observed sky

Conventions: degrees at every interface; pixel (0, 0) is the centre of the top-left pixel, x
right, y down; star ids are Bright Star Catalogue HR numbers. Bad input raises ValueError with the
CLI's message. detect, identify, solve and calibrate release the GIL: threads run in parallel.
See docs/python.md.
)doc";
  module.attr("__version__") = STARCAL_VERSION;
  module.attr("SPOT_SATURATED") = python::kSpotSaturated;
  module.attr("SPOT_BLENDED") = python::kSpotBlended;
  module.attr("SPOT_CLUTTERED") = python::kSpotCluttered;
  python::bindErrors(module);
  python::bindSky(module);
  python::bindCamera(module);
  python::bindFrames(module);
  python::bindCalibration(module);
}
