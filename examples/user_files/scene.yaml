# the scene of `splineopt avoid` in the README: metres, radians (URDF roll-pitch-yaw)
obstacles:
  - name: ball
    type: sphere
    radius: 0.1
    pose: {xyz: [0.6849, -0.1997, 0.5847]}
  - name: table
    type: box
    size: [1.2, 1.2, 0.04]
    pose: {xyz: [0.0, 0.0, -0.12]}
  - name: scan
    type: points
    file: scan.npy
    resolution: 0.01
    pose: {xyz: [-0.45, -0.45, 0.3], rpy: [0.0, 0.0, 0.4]}
