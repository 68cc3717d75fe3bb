// consumer SONG OUT.glb JOINTS.txt [SEED]: a dance through the installed library only (one
// header, one library), saved as .glb, and its joint positions at 60 fps written as text (one
// line per frame: 24 x (x y z), metres), for tests/install/install_test.cpp to compare with the
// installed `danceformer generate --seed 1`. Prints the model it found and the dance's figures.
#include <danceformer/danceformer.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <iostream>

int main(int argc, char** argv) {
  if (argc < 4) {
    std::cerr << "usage: consumer SONG OUT.glb JOINTS.txt [SEED]\n";
    return 1;
  }
  try {
    danceformer::GenerateOptions options;
    options.seed = argc > 4 ? std::strtoull(argv[4], nullptr, 10) : 1;
    const danceformer::Dance dance = danceformer::generate(argv[1], options);
    dance.save(argv[2]);
    std::ofstream out(argv[3]);
    out.precision(9);
    for (const danceformer::JointPositions& frame : dance.joint_positions(60)) {
      for (const danceformer::Vec3& p : frame) out << p[0] << ' ' << p[1] << ' ' << p[2] << ' ';
      out << '\n';
    }
    std::cout << "danceformer " << danceformer::version() << ", model " << danceformer::default_model_path().string()
              << "\n"
              << "dance: " << dance.duration_s() << " s, " << dance.beat_times().size() << " beats, "
              << dance.key_times().size() << " key poses, " << danceformer::joint_names()[0] << " first\n";
  } catch (const danceformer::Error& e) {
    std::cerr << "error (" << e.exit_code() << "): " << e.what() << "\n";
    return e.exit_code();
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 5;
  }
  return 0;
}
