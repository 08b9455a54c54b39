# prism view: the graph and a float viewer in the browser (docs/view.md). cpp-httplib is Debian's
# libcpp-httplib-dev (its compiled library, through pkg-config in the top CMakeLists); the drag's
# WebSocket is Boost.Beast (libboost-dev, header-only); the page is viewer/web, served from the
# source tree.
add_library(prism_viewer STATIC session.cpp history.cpp display.cpp server.cpp live.cpp)
target_include_directories(prism_viewer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(prism_viewer PUBLIC prism_core PRIVATE PkgConfig::HTTPLIB PkgConfig::DEFLATE Boost::headers Threads::Threads)
target_compile_definitions(prism_viewer PUBLIC PRISM_VIEWER_WEB_DIR="${CMAKE_CURRENT_SOURCE_DIR}/web")
