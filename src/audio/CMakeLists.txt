find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
# soxr (libsoxr-dev) is the resampler librosa 0.10 uses (soxr_hq) and about 6x faster than
# libsamplerate's SINC_MEDIUM; without it decode.cpp falls back to libsamplerate.
pkg_check_modules(SOXR IMPORTED_TARGET soxr)
# FFmpeg's libraries (libavformat-dev, libavcodec-dev, libswresample-dev, libavutil-dev) decode
# what libsndfile cannot (M4A/AAC, ...) or stops in; without them only libsndfile decodes.
pkg_check_modules(FFMPEG IMPORTED_TARGET libavformat libavcodec libswresample libavutil)
set(audio_libs PkgConfig::SNDFILE PkgConfig::SAMPLERATE)
if(SOXR_FOUND)
  list(APPEND audio_libs PkgConfig::SOXR)
else()
  message(STATUS "soxr not found: audio resampling uses libsamplerate SINC_MEDIUM_QUALITY")
endif()
if(FFMPEG_FOUND)
  # Headers only: decode.cpp loads the libraries with dlopen when a file needs them (linked, their
  # dependencies cost every process 48 ms at start; docs/PERFORMANCE.md "Process start").
  list(APPEND audio_libs ${CMAKE_DL_LIBS})
else()
  message(STATUS "FFmpeg's libraries not found: audio is decoded by libsndfile only (no M4A/AAC)")
endif()
danceformer_add_stage(audio DEPS base SYSTEM ${audio_libs})
if(FFMPEG_FOUND)
  target_include_directories(danceformer_audio SYSTEM PRIVATE ${FFMPEG_INCLUDE_DIRS})
endif()
target_compile_definitions(danceformer_audio PRIVATE DANCEFORMER_HAVE_SOXR=$<BOOL:${SOXR_FOUND}>
                           DANCEFORMER_HAVE_FFMPEG=$<BOOL:${FFMPEG_FOUND}>)
