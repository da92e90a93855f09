# Loop closure and motors of the URDF beside this file (Extended-URDF sidecar,
# Gepetto example-parallel-robots convention). 'gravity' [m/s^2] is pinfivebar's.
closed_loop: [['tip_left', 'tip_right']]
type: ['3d']
name_mot: ['motor_left', 'motor_right']
gravity: [0.0, 0.0, -9.81]
