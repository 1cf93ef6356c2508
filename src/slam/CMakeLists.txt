# SLAM modules (DESIGN.md §5). The ORB front end lives in features/; tracking and mapping follow.
add_subdirectory(features)
add_subdirectory(direct)
