find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
# soxr (libsoxr-dev) is the resampler librosa 0.10 uses (soxr_hq) and about 6x faster than
# libsamplerate's SINC_MEDIUM; without it decode.cpp falls back to libsamplerate.
pkg_check_modules(SOXR IMPORTED_TARGET soxr)
if(SOXR_FOUND)
  danceformer_add_stage(audio DEPS base SYSTEM PkgConfig::SNDFILE PkgConfig::SAMPLERATE PkgConfig::SOXR)
  target_compile_definitions(danceformer_audio PRIVATE DANCEFORMER_HAVE_SOXR=1)
else()
  message(STATUS "soxr not found: audio resampling uses libsamplerate SINC_MEDIUM_QUALITY")
  danceformer_add_stage(audio DEPS base SYSTEM PkgConfig::SNDFILE PkgConfig::SAMPLERATE)
endif()
