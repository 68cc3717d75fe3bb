// The Python module `danceformer` (pybind11) over the public C++ API (include/danceformer/
// danceformer.h): docs/API.md, "Python".
//
//   import danceformer
//   d = danceformer.generate("song.mp3", seed=1)
//   d.save("dance.glb")
//   xyz = d.joint_positions(fps=60)   # numpy (frames, 24, 3), metres, y up
//
// Errors raise danceformer.Error (a RuntimeError) or its subclasses, with the command line's
// messages: UsageError (also a ValueError: a bad option), InputError, ModelError, OutputError,
// InternalError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <optional>
#include <string>
#include <vector>

#include "danceformer/danceformer.h"

namespace py = pybind11;

namespace {

// The exception classes, made once at import.
struct Exceptions {
  PyObject* error = nullptr;
  PyObject* usage = nullptr;
  PyObject* input = nullptr;
  PyObject* model = nullptr;
  PyObject* output = nullptr;
  PyObject* internal = nullptr;
};
Exceptions& exceptions() {
  static Exceptions e;
  return e;
}

PyObject* new_exception(py::module_& m, const char* name, PyObject* bases, const char* doc) {
  const std::string full = std::string("danceformer.") + name;
  PyObject* type = PyErr_NewExceptionWithDoc(full.c_str(), doc, bases, nullptr);
  if (!type) throw py::error_already_set();
  m.add_object(name, py::handle(type));
  return type;
}

py::array_t<double> positions_array(const std::vector<danceformer::JointPositions>& frames) {
  py::array_t<double> a({static_cast<py::ssize_t>(frames.size()), static_cast<py::ssize_t>(danceformer::kNumJoints),
                         static_cast<py::ssize_t>(3)});
  auto v = a.mutable_unchecked<3>();
  for (size_t f = 0; f < frames.size(); ++f)
    for (int j = 0; j < danceformer::kNumJoints; ++j)
      for (int c = 0; c < 3; ++c) v(f, j, c) = frames[f][static_cast<size_t>(j)][static_cast<size_t>(c)];
  return a;
}

py::array_t<double> vector_array(const std::vector<double>& x) {
  py::array_t<double> a(static_cast<py::ssize_t>(x.size()));
  std::copy(x.begin(), x.end(), a.mutable_data());
  return a;
}

}  // namespace

PYBIND11_MODULE(danceformer, m) {
  m.doc() =
      "danceformer: music to 3D dance on the 24-joint SMPL skeleton (DanceFormer, AAAI 2022).\n\n"
      "    d = danceformer.generate('song.mp3', seed=1)\n"
      "    d.save('dance.glb')                 # .glb .gltf .fbx .bvh .json\n"
      "    xyz = d.joint_positions(fps=60)     # numpy (frames, 24, 3), metres, y up\n\n"
      "The same dance as `danceformer generate song.mp3 --seed 1 -o dance.glb`.";
  m.attr("__version__") = danceformer::version();

  Exceptions& ex = exceptions();
  ex.error = new_exception(m, "Error", PyExc_RuntimeError, "Any danceformer error; .exit_code is the command's.");
  {
    py::tuple bases = py::make_tuple(py::handle(ex.error), py::handle(PyExc_ValueError));
    ex.usage = new_exception(m, "UsageError", bases.ptr(), "A bad option or output extension (also a ValueError).");
  }
  ex.input = new_exception(m, "InputError", ex.error, "A missing, unreadable or unsupported song or file.");
  ex.model = new_exception(m, "ModelError", ex.error, "A missing, corrupt or incompatible model file.");
  ex.output = new_exception(m, "OutputError", ex.error, "An output that cannot be written.");
  ex.internal = new_exception(m, "InternalError", ex.error, "A bug: an invariant did not hold.");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const danceformer::Error& e) {
      const Exceptions& x = exceptions();
      PyObject* type = x.error;
      switch (e.kind()) {
        case danceformer::Error::Kind::kUsage: type = x.usage; break;
        case danceformer::Error::Kind::kInput: type = x.input; break;
        case danceformer::Error::Kind::kModel: type = x.model; break;
        case danceformer::Error::Kind::kOutput: type = x.output; break;
        case danceformer::Error::Kind::kInternal: type = x.internal; break;
      }
      py::object err = py::reinterpret_steal<py::object>(PyObject_CallFunction(type, "s", e.what()));
      if (!err) return;  // the call set a Python error already
      err.attr("exit_code") = e.exit_code();
      PyErr_SetObject(type, err.ptr());
    }
  });

  py::class_<danceformer::Dance>(m, "Dance", "A generated dance (immutable).")
      .def("save", [](const danceformer::Dance& d, const std::filesystem::path& path, const std::string& rig,
                      bool bake) { d.save(path, danceformer::SaveOptions{rig, bake}); },
           py::arg("path"), py::kw_only(), py::arg("rig") = "smpl", py::arg("bake") = false,
           py::call_guard<py::gil_scoped_release>(),
           "Writes the dance; the format from the extension (.glb .gltf .fbx .bvh .json), as `generate -o`.\n"
           "rig: joint names smpl, mixamo, unreal or unity; bake: LINEAR glTF keys for an uncleaned dance.")
      .def("joint_positions",
           [](const danceformer::Dance& d, double fps) {
             std::vector<danceformer::JointPositions> frames;
             {
               py::gil_scoped_release release;
               frames = d.joint_positions(fps);
             }
             return positions_array(frames);
           },
           py::kw_only(), py::arg("fps") = 60.0,
           "World joint positions at t = k / fps, k = 0 .. floor(duration * fps): numpy (frames, 24, 3), "
           "metres, y up, SMPL joint order (danceformer.joint_names).")
      .def("joint_positions_at",
           [](const danceformer::Dance& d, double t) {
             const danceformer::JointPositions p = d.joint_positions_at(t);
             py::array_t<double> a({static_cast<py::ssize_t>(danceformer::kNumJoints), static_cast<py::ssize_t>(3)});
             auto v = a.mutable_unchecked<2>();
             for (int j = 0; j < danceformer::kNumJoints; ++j)
               for (int c = 0; c < 3; ++c) v(j, c) = p[static_cast<size_t>(j)][static_cast<size_t>(c)];
             return a;
           },
           py::arg("t"), "World joint positions at time t (s): numpy (24, 3).")
      .def_property_readonly("duration", &danceformer::Dance::duration_s,
                             "The dance's length in seconds (its last key: the song's duration less 1 ms).")
      .def_property_readonly("song_duration", &danceformer::Dance::song_duration_s, "The song's duration in seconds.")
      .def_property_readonly("fps", &danceformer::Dance::fps, "The frame rate of the dense motion.")
      .def_property_readonly("beat_times", [](const danceformer::Dance& d) { return vector_array(d.beat_times()); },
                             "The music's beats (s): numpy (beats,).")
      .def_property_readonly("key_times", [](const danceformer::Dance& d) { return vector_array(d.key_times()); },
                             "The key poses' times (s): numpy (keys,).")
      .def_property_readonly("tempo", &danceformer::Dance::tempo_bpm, "The tracked tempo (BPM; 0 when beats were given).")
      .def("__repr__", [](const danceformer::Dance& d) {
        return "<danceformer.Dance " + std::to_string(d.duration_s()) + " s, " + std::to_string(d.key_times().size()) +
               " key poses, " + std::to_string(d.fps()) + " fps>";
      });

  m.def(
      "generate",
      [](const std::filesystem::path& song, std::uint64_t seed, double fps, std::optional<std::filesystem::path> model_path,
         double bpm, std::optional<std::vector<double>> beat_times, bool cleanup, double max_key_bpm,
         std::optional<std::filesystem::path> keyposes, double energy, std::optional<double> pulse) {
        danceformer::GenerateOptions o;
        o.seed = seed;
        o.fps = fps;
        if (model_path) o.model_path = *model_path;
        o.bpm = bpm;
        if (beat_times) o.beat_times = *beat_times;
        o.cleanup = cleanup;
        o.max_key_bpm = max_key_bpm;
        if (keyposes) o.keyposes = *keyposes;
        o.energy = energy;
        if (pulse) o.pulse = *pulse;
        py::gil_scoped_release release;
        return danceformer::generate(song, o);
      },
      py::arg("song"), py::kw_only(), py::arg("seed") = 1, py::arg("fps") = 60.0, py::arg("model_path") = py::none(),
      py::arg("bpm") = 0.0, py::arg("beat_times") = py::none(), py::arg("cleanup") = true,
      py::arg("max_key_bpm") = 135.0, py::arg("keyposes") = py::none(), py::arg("energy") = 1.0,
      py::arg("pulse") = py::none(),
      "Makes a dance for a song (WAV, FLAC, OGG, MP3, ...), as `danceformer generate` does.\n"
      "seed, fps, model_path (default: the installed model), bpm (0: estimate), beat_times (instead of\n"
      "tracking), cleanup, max_key_bpm, keyposes (an edited dance's .json), energy (the key poses'\n"
      "calibrated key speed times this, in [0.25, 4]), pulse (the beat pulse's depth\n"
      "on any key grid, in [0, 0.9]; None: the model's, on a coarse grid). Raises danceformer.Error.");
  m.def("default_model_path", &danceformer::default_model_path, "Where generate finds the default model.");
  std::vector<std::string> names(danceformer::joint_names().begin(), danceformer::joint_names().end());
  m.attr("joint_names") = py::tuple(py::cast(names));
  m.attr("joint_parents") = py::tuple(py::cast(std::vector<int>(danceformer::joint_parents().begin(),
                                                                danceformer::joint_parents().end())));
}
