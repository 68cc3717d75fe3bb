find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
danceformer_add_stage(audio DEPS base SYSTEM PkgConfig::SNDFILE PkgConfig::SAMPLERATE)
