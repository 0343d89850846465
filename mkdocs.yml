site_name: drivable
site_description: Where a mobile robot can drive, from actuated 2-D laser sweeps and 3-D LiDAR scans
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - What the demo prints: demo.md
  - Tutorials:
      - "Build the thesis' sensor head": tutorials/thesis-hardware.md
      - The robot, live: tutorials/live-robot.md
      - drivable on a ROS 2 robot: tutorials/ros2-robot.md
      - Classify a LiDAR dataset on a cluster: tutorials/dataset-cluster.md
      - "Read your robot's bag": tutorials/robot-bag.md
  - How-tos:
      - Tune for a new robot: howto/tune-for-a-new-robot.md
      - Add a classifier: howto/add-a-classifier.md
      - Add a device: howto/add-a-device.md
  - Reference:
      - Command line: reference/cli.md
      - What each command does: reference/commands.md
      - Configuration, robot and rig files: configuration.md
      - File formats: reference/formats.md
      - Python API: reference/api.md
  - Explanation:
      - The methods: explanation/methods.md
      - "The thesis' chapters in the code": explanation/thesis-map.md
  - Results: results.md
  - Development: development.md
markdown_extensions:
  - tables
  - admonition
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
exclude_docs: |
  /*.png.txt
