# Install rules and the Debian package (CPack DEB), for the host (amd64) and the aarch64 cross
# build (arm64). docs/DEPLOYMENT.md; scripts/deploy_check.sh builds, lints and install-tests both.
#
#   cmake --build build/release --target lumaslam && (cd build/release && cpack -G DEB)
#
# Layout (Debian 12): /usr/bin/lumaslam, /etc/lumaslam/*.yaml (conffiles),
# /lib/systemd/system/lumaslam{,@}.service, /usr/lib/sysusers.d/lumaslam.conf,
# /lib/udev/rules.d/60-lumaslam-gpio.rules, /usr/share/doc/lumaslam/ (README, docs, examples).
# The binary's own install rule is in src/app/CMakeLists.txt.

set(_pkg ${PROJECT_SOURCE_DIR}/packaging/debian)

# Fixed system paths, not GNUInstallDirs: the units and sysusers.d name them literally, and
# systemd/udev only read these directories. Cache variables for another distribution. Being
# absolute, they ignore --prefix: `cmake --install` writes them into the running system unless
# DESTDIR is set (install through the .deb instead).
set(LUMASLAM_INSTALL_CONFDIR "/etc/lumaslam" CACHE PATH "configuration directory")
set(LUMASLAM_INSTALL_UNITDIR "/lib/systemd/system" CACHE PATH "systemd system unit directory")
set(LUMASLAM_INSTALL_SYSUSERSDIR "/usr/lib/sysusers.d" CACHE PATH "sysusers.d directory")
set(LUMASLAM_INSTALL_UDEVRULESDIR "/lib/udev/rules.d" CACHE PATH "udev rules directory")
set(LUMASLAM_INSTALL_DOCDIR "share/doc/lumaslam") # below the prefix (/usr)

install(FILES ${PROJECT_SOURCE_DIR}/config/default.yaml ${PROJECT_SOURCE_DIR}/config/camera-example.yaml
              ${PROJECT_SOURCE_DIR}/config/camera-example.txt ${PROJECT_SOURCE_DIR}/config/board-4core.yaml
        DESTINATION ${LUMASLAM_INSTALL_CONFDIR} PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/lumaslam.service ${PROJECT_SOURCE_DIR}/systemd/lumaslam@.service
        DESTINATION ${LUMASLAM_INSTALL_UNITDIR})
install(FILES ${PROJECT_SOURCE_DIR}/systemd/sysusers.d/lumaslam.conf DESTINATION ${LUMASLAM_INSTALL_SYSUSERSDIR})
install(FILES ${PROJECT_SOURCE_DIR}/systemd/udev/60-lumaslam-gpio.rules DESTINATION ${LUMASLAM_INSTALL_UDEVRULESDIR})
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${LUMASLAM_INSTALL_DOCDIR})
file(GLOB _lumaslam_docs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${_lumaslam_docs} DESTINATION ${LUMASLAM_INSTALL_DOCDIR})
install(FILES "${PROJECT_SOURCE_DIR}/systemd/lumaslam@.service.d/cpu-affinity.conf.example"
              "${PROJECT_SOURCE_DIR}/systemd/lumaslam@.service.d/realtime-capabilities.conf.example"
        DESTINATION ${LUMASLAM_INSTALL_DOCDIR}/examples)
install(FILES ${_pkg}/copyright DESTINATION ${LUMASLAM_INSTALL_DOCDIR})
install(FILES ${_pkg}/lintian-overrides DESTINATION share/lintian/overrides RENAME lumaslam)

# ---- package version and changelog ---------------------------------------------------------
# Debian revision: bump for a packaging-only change; reset to 1 with a new PROJECT_VERSION.
set(LUMASLAM_DEB_RELEASE 1)
set(_deb_version "${PROJECT_VERSION}-${LUMASLAM_DEB_RELEASE}")
# packaging/debian/changelog is kept by hand; its newest entry must be this version.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_pkg}/changelog)
file(STRINGS ${_pkg}/changelog _changelog_top LIMIT_COUNT 1)
if(NOT _changelog_top MATCHES "^lumaslam \\(${_deb_version}\\) ")
  message(FATAL_ERROR "lumaslam: packaging/debian/changelog starts with '${_changelog_top}', "
                      "expected an entry for version ${_deb_version} (PROJECT_VERSION-LUMASLAM_DEB_RELEASE): "
                      "add one at the top")
endif()
find_program(LUMASLAM_GZIP gzip)
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/packaging)
if(LUMASLAM_GZIP)
  # -n: no name/timestamp, so the package is reproducible (lintian also wants -9).
  execute_process(COMMAND ${LUMASLAM_GZIP} -9nc ${_pkg}/changelog
                  OUTPUT_FILE ${CMAKE_CURRENT_BINARY_DIR}/packaging/changelog.Debian.gz)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/packaging/changelog.Debian.gz DESTINATION ${LUMASLAM_INSTALL_DOCDIR})
endif()

# ---- CPack DEB -----------------------------------------------------------------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME lumaslam)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)   # the cross build is RelWithDebInfo (57 MB with debug info)
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/packages)
set(CPACK_DEBIAN_PACKAGE_RELEASE ${LUMASLAM_DEB_RELEASE})
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)   # lumaslam_0.1.0-1_arm64.deb
set(LUMASLAM_DEB_MAINTAINER "lumaslam developers <lumaslam@example.org>" CACHE STRING
    "Maintainer: field of the .deb (placeholder until the project names one)")
set(CPACK_PACKAGE_CONTACT "${LUMASLAM_DEB_MAINTAINER}")
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "${LUMASLAM_DEB_MAINTAINER}")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# The synopsis (first line of Description:) and the extended description (CPack indents it).
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "photometrically calibrated monocular visual SLAM daemon")
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "lumaslam is a real-time, photometrically calibrated hybrid (direct and
feature-based) monocular visual SLAM system for embedded boards. It reads
frames and their exposure times from a camera or a recorded dataset and runs
as a hardened systemd service: lumaslam.service, or lumaslam@NAME.service
with /etc/lumaslam/NAME.yaml for each camera. The same binary renders
synthetic test sequences and evaluates trajectories.")

# Architecture: the target's, in Debian's spelling.
if(CMAKE_CROSSCOMPILING)
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
    set(_deb_arch arm64)
  elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
    set(_deb_arch armhf)
  else()
    message(FATAL_ERROR "lumaslam: no Debian architecture known for CMAKE_SYSTEM_PROCESSOR ${CMAKE_SYSTEM_PROCESSOR}")
  endif()
else()
  find_program(LUMASLAM_DPKG dpkg)
  if(LUMASLAM_DPKG)
    execute_process(COMMAND ${LUMASLAM_DPKG} --print-architecture OUTPUT_VARIABLE _deb_arch
                    OUTPUT_STRIP_TRAILING_WHITESPACE)
  endif()
endif()
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE ${_deb_arch})

# Depends. Host build: dpkg-shlibdeps computes them from the binary. Cross build: dpkg-shlibdeps
# cannot, because the arm64 libraries are unpacked into a sysroot, not installed (no dpkg
# database or symbols files for them); packaging/debian/depends.cross lists the Debian
# packages instead (the names are the same on every architecture). scripts/deploy_check.sh
# fails when the list no longer covers the aarch64 binary's DT_NEEDED libraries.
# systemd-sysusers (postinst) comes from systemd, or from one of the standalone providers.
set(_deb_depends "systemd | systemd-standalone-sysusers | systemd-sysusers")
if(CMAKE_CROSSCOMPILING)
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS OFF)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_pkg}/depends.cross)
  file(STRINGS ${_pkg}/depends.cross _cross_depends REGEX "^[a-z0-9]")
  list(PREPEND _cross_depends "${_deb_depends}")
  list(JOIN _cross_depends ", " _deb_depends)
else()
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
endif()
set(CPACK_DEBIAN_PACKAGE_DEPENDS "${_deb_depends}")

# Maintainer scripts and conffiles (every file under /etc/lumaslam: dpkg keeps local changes on
# upgrade and asks before replacing a changed one).
set(_conffiles "")
foreach(f default.yaml camera-example.yaml camera-example.txt board-4core.yaml)
  string(APPEND _conffiles "${LUMASLAM_INSTALL_CONFDIR}/${f}\n")
endforeach()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/packaging/conffiles "${_conffiles}")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${_pkg}/postinst ${_pkg}/prerm ${_pkg}/postrm ${CMAKE_CURRENT_BINARY_DIR}/packaging/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)

include(CPack)
