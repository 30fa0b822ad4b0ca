$schema: "https://json-schema.org/draft/2020-12/schema"
title: dexdata configuration
description: >
  Schema of config/config.yaml. Validated first thing in the Snakefile (snakemake.utils.validate)
  and by `dexdata config check`. Unknown keys are errors everywhere.
type: object
additionalProperties: false
required: [seed, device, workdir, kernel_cache, objects, grasp, hands]
$defs:
  pos_number: {type: number, exclusiveMinimum: 0}
  nonneg_number: {type: number, minimum: 0}
  pos_int: {type: integer, minimum: 1}
  name: {type: string, pattern: "^[A-Za-z0-9_]+$"}
  split:
    enum: [train, test]
    description: every object of the source is in this split (no default, so objects.test_fraction decides from the object id)
  joint_map:
    type: object
    additionalProperties: {type: number}
  hand_entry:
    type: object
    additionalProperties: false
    required: [description, format, root_link, actuated, fingertips, palm_link, thumb_tip, middle_tip, license]
    properties:
      description: {type: string, description: "URDF/MJCF path: absolute, relative to the repo, or package://<python package>/<path>"}
      format: {enum: [urdf, mjcf]}
      root_link: {type: string}
      actuated: {type: array, items: {type: string}, minItems: 1}
      mimic:
        type: object
        additionalProperties:
          type: object
          additionalProperties: false
          required: [source]
          properties:
            source: {type: string}
            multiplier: {type: number, default: 1.0}
            offset: {type: number, default: 0.0}
      locked: {$ref: "#/$defs/joint_map"}
      fingertips: {type: array, items: {type: string}, minItems: 1}
      palm_link: {type: string}
      thumb_tip: {type: string}
      middle_tip: {type: string}
      spheres_per_link: {$ref: "#/$defs/pos_int"}
      license: {type: string}
properties:
  seed: {type: integer, minimum: 0}
  device: {type: string, pattern: "^(cpu|cuda(:[0-9]+)?)$"}
  workdir: {type: string, minLength: 1}
  kernel_cache: {type: string, minLength: 1}
  objects:
    type: object
    additionalProperties: false
    required: [sources, scales]
    properties:
      sources:
        type: array
        minItems: 1
        items:
          type: object
          required: [type, name]
          oneOf:
            - properties:
                type: {const: procedural}
                name: {$ref: "#/$defs/name"}
                count: {type: integer, minimum: 1}
                families:
                  oneOf:
                    - {const: all}
                    - {type: array, items: {type: string}, minItems: 1}
                split: {$ref: "#/$defs/split"}
              required: [count]
              additionalProperties: false
            - properties:
                type: {const: mesh_dir}
                name: {$ref: "#/$defs/name"}
                path: {type: string}
                limit: {$ref: "#/$defs/pos_int"}
                multi_part: {type: boolean, default: false}
                split: {$ref: "#/$defs/split"}
              required: [path]
              additionalProperties: false
            - properties:
                type: {const: dexgraspnet}
                name: {$ref: "#/$defs/name"}
                path: {type: string}
                limit: {$ref: "#/$defs/pos_int"}
                split: {$ref: "#/$defs/split"}
              required: [path]
              additionalProperties: false
      scales:
        type: array
        minItems: 1
        uniqueItems: true
        items: {$ref: "#/$defs/pos_number"}
      test_fraction: {type: number, minimum: 0, maximum: 1, default: 0.2}
      density_kg_m3: {$ref: "#/$defs/pos_number", default: 500.0}
      min_thickness_m: {$ref: "#/$defs/nonneg_number", default: 0.002}
      repair:
        type: object
        additionalProperties: false
        default: {}
        properties:
          remesh_pitch: {type: number, exclusiveMinimum: 0, maximum: 0.5, default: 0.02}
          min_faces: {type: integer, minimum: 1, default: 4}
          max_faces: {type: integer, minimum: 100, default: 20000}
          allow_multiple_bodies: {type: boolean, default: false}
      coacd:
        type: object
        additionalProperties: false
        default: {}
        properties:
          threshold: {type: number, minimum: 0.01, maximum: 1, default: 0.05}
          max_convex_hull: {type: integer, minimum: -1, default: 16}
          preprocess_resolution: {type: integer, minimum: 10, default: 40}
          resolution: {type: integer, minimum: 100, default: 2000}
          mcts_iterations: {type: integer, minimum: 10, default: 100}
          mcts_nodes: {type: integer, minimum: 1, default: 20}
          mcts_max_depth: {type: integer, minimum: 1, default: 3}
      point_cloud:
        type: object
        additionalProperties: false
        default: {}
        properties:
          num_points: {type: integer, minimum: 16, default: 1024}
          oversample: {type: integer, minimum: 1, default: 8}
      stable_poses:
        type: object
        additionalProperties: false
        default: {}
        properties:
          max_poses: {type: integer, minimum: 1, default: 4}
          min_probability: {type: number, minimum: 0, maximum: 1, default: 0.02}
          table_margin_m: {$ref: "#/$defs/nonneg_number", default: 0.0005}
          settle_time_s: {$ref: "#/$defs/pos_number", default: 1.0}
          max_translation_m: {$ref: "#/$defs/pos_number", default: 0.01}
          max_rotation_deg: {$ref: "#/$defs/pos_number", default: 5.0}
          object_mass_kg: {$ref: "#/$defs/pos_number", default: 0.1}
          static_friction: {$ref: "#/$defs/nonneg_number", default: 0.5}
          dynamic_friction: {$ref: "#/$defs/nonneg_number", default: 0.5}
      sim:
        type: object
        additionalProperties: false
        default: {}
        properties:
          timestep_s: {$ref: "#/$defs/pos_number", default: 0.01}
          solver_position_iterations: {type: integer, minimum: 1, default: 30}
          solver_velocity_iterations: {type: integer, minimum: 0, default: 1}
          contact_offset_m: {$ref: "#/$defs/pos_number", default: 0.001}
  grasp:
    type: object
    additionalProperties: false
    required: [scene, scales, steps]
    properties:
      scene: {enum: [table, free], default: table}
      shard_size: {type: integer, minimum: 1, default: 8}
      scales: {type: array, minItems: 1, items: {$ref: "#/$defs/pos_number"}}
      poses_per_scale: {type: integer, minimum: 1, default: 1}
      grasps_per_item: {type: integer, minimum: 1, default: 8}
      steps: {type: integer, minimum: 0}
      batch_size: {type: integer, minimum: 1, default: 1024}
      max_dist_m: {$ref: "#/$defs/pos_number", default: 1.0}
      weights:
        type: object
        additionalProperties: false
        default: {}
        properties:
          fc: {$ref: "#/$defs/nonneg_number", default: 1.0}
          dis: {$ref: "#/$defs/nonneg_number", default: 100.0}
          sdf: {$ref: "#/$defs/nonneg_number", default: 100.0}
          self: {$ref: "#/$defs/nonneg_number", default: 10.0}
          joint: {$ref: "#/$defs/nonneg_number", default: 1.0}
      annealing:
        type: object
        additionalProperties: false
        default: {}
        properties:
          step_size: {$ref: "#/$defs/pos_number", default: 0.005}
          stepsize_period: {type: integer, minimum: 1, default: 50}
          step_decay: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.95}
          mu: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.98}
          starting_temperature: {$ref: "#/$defs/pos_number", default: 18.0}
          temperature_decay: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.95}
          annealing_period: {type: integer, minimum: 1, default: 30}
          switch_possibility: {type: number, minimum: 0, maximum: 1, default: 0.5}
      init:
        type: object
        additionalProperties: false
        default: {}
        properties:
          distance_lower_m: {$ref: "#/$defs/nonneg_number", default: 0.05}
          distance_upper_m: {$ref: "#/$defs/nonneg_number", default: 0.1}
          theta_lower: {type: number, default: -0.5235987755982988}
          theta_upper: {type: number, default: 0.5235987755982988}
          jitter_strength: {$ref: "#/$defs/nonneg_number", default: 0.1}
          closed_fraction: {type: number, minimum: 0, maximum: 1, default: 0.25}
          min_normal_z: {type: number, minimum: -1, maximum: 1, default: -0.2}
          table_clearance_m: {$ref: "#/$defs/nonneg_number", default: 0.005}
          oversample: {type: integer, minimum: 1, default: 4}
          num_contacts: {type: integer, minimum: 1, default: 4}
      keep:
        type: object
        additionalProperties: false
        default: {}
        properties:
          max_e_fc: {$ref: "#/$defs/nonneg_number"}
          max_e_dis: {$ref: "#/$defs/nonneg_number"}
          max_e_sdf: {$ref: "#/$defs/nonneg_number"}
          max_e_self: {$ref: "#/$defs/nonneg_number"}
          max_e_joint: {$ref: "#/$defs/nonneg_number"}
          max_energy: {$ref: "#/$defs/nonneg_number"}
      metrics:
        type: object
        additionalProperties: false
        default: {}
        properties:
          simulate: {type: boolean, default: true}
          sim_test:
            type: object
            additionalProperties: false
            default: {}
            description: the grasp test (dexdata.physics.SimTestParams; the physics backend's six-direction test)
            properties:
              friction: {$ref: "#/$defs/nonneg_number", default: 1.0}
              object_mass_kg: {$ref: "#/$defs/pos_number", default: 0.1}
              stiffness: {$ref: "#/$defs/pos_number", default: 5.0}
              damping: {$ref: "#/$defs/nonneg_number", default: 0.1}
              force_limit: {$ref: "#/$defs/pos_number", default: 50.0}
              squeeze_rad: {$ref: "#/$defs/nonneg_number", default: 0.1}
              squeeze_m: {$ref: "#/$defs/nonneg_number", default: 0.005}
              settle_time_s: {$ref: "#/$defs/nonneg_number", default: 0.3}
              test_time_s: {$ref: "#/$defs/pos_number", default: 1.0}
              acceleration_m_s2: {$ref: "#/$defs/pos_number", default: 9.8}
              max_translation_m: {$ref: "#/$defs/pos_number", default: 0.02}
  trajectories:
    type: object
    additionalProperties: false
    default: {}
    description: the trajectories stage (dexdata.motion)
    properties:
      lift:
        type: object
        additionalProperties: false
        default: {}
        description: lift demonstrations (dexdata.motion.lift.LiftTrajectoryParams)
        properties:
          num_frames: {type: integer, minimum: 4, default: 64}
          control_hz: {$ref: "#/$defs/pos_number", default: 25.0}
          reach_frames: {type: integer, minimum: 2, default: 24}
          close_frames: {type: integer, minimum: 1, default: 12}
          squeeze_frames: {type: integer, minimum: 0, default: 4}
          start_distance_lower_m: {$ref: "#/$defs/nonneg_number", default: 0.15}
          start_distance_upper_m: {$ref: "#/$defs/nonneg_number", default: 0.25}
          start_cone_deg: {type: number, minimum: 0, maximum: 180, default: 45.0}
          start_rotation_deg: {type: number, minimum: 0, maximum: 180, default: 30.0}
          start_joint_jitter: {$ref: "#/$defs/nonneg_number", default: 0.1}
          start_min_height_m: {$ref: "#/$defs/nonneg_number", default: 0.05}
          pregrasp_backoff_m: {$ref: "#/$defs/pos_number", default: 0.06}
          pregrasp_open_rad: {$ref: "#/$defs/nonneg_number", default: 0.4}
          pregrasp_open_m: {$ref: "#/$defs/nonneg_number", default: 0.01}
          squeeze_rad: {$ref: "#/$defs/nonneg_number", default: 0.4}
          squeeze_m: {$ref: "#/$defs/nonneg_number", default: 0.005}
          lift_height_m: {$ref: "#/$defs/pos_number", default: 0.4}
          lift_margin_m: {$ref: "#/$defs/nonneg_number", default: 0.05}
          reach_iterations: {type: integer, minimum: 0, default: 100}
          reach_lr: {$ref: "#/$defs/pos_number", default: 0.003}
          w_smooth: {$ref: "#/$defs/nonneg_number", default: 1.0}
          w_sdf: {$ref: "#/$defs/nonneg_number", default: 100.0}
          clear_tolerance_m: {$ref: "#/$defs/nonneg_number", default: 0.001}
  simulate:
    type: object
    additionalProperties: false
    default: {}
    description: the simulate stage (dexdata.sim.stage, dexdata.physics)
    properties:
      backend:
        enum: [mjwarp, mujoco, sapien]
        default: sapien
        description: the physics backend of every simulation (dexdata.physics.available_backends(), sapien, mujoco, mjwarp; every backend simulates lifts, articulated objects and grasp tests)
      require:
        type: array
        default: []
        items: {enum: [mjwarp, mujoco, sapien]}
        description: >-
          cross-engine labels (docs/simulate.md): every lift and articulation trajectory is also labelled by these
          engines (names of dexdata.physics.available_backends(), backend first, each once), and a trajectory
          succeeds only when every engine listed here says success; empty: backend alone decides
      preview_count: {type: integer, minimum: 1, default: 3}
      mujoco:
        type: object
        additionalProperties: false
        default: {}
        description: >-
          MuJoCo's contact and stepping constants (dexdata.physics.mujoco.MujocoParams), shared by the mujoco and
          mjwarp engines; read only by jobs that simulate in one of them (docs/simulate.md, "Label agreement study")
        properties:
          substeps: {type: integer, minimum: 1, default: 32, description: MuJoCo steps per objects.sim time step}
          solref:
            type: array
            minItems: 2
            maxItems: 2
            items: {type: number}
            default: [0.000625, 2.0]
            description: contact solref (time constant in s, damping ratio) of every geom
          solimp:
            type: array
            minItems: 5
            maxItems: 5
            items: {type: number}
            default: [0.9, 0.95, 0.001, 0.5, 2.0]
            description: contact solimp (dmin, dmax, width in m, midpoint, power) of every geom
          condim: {enum: [1, 3, 4, 6], default: 4, description: contact dimensionality (4 adds torsional friction)}
          torsional_friction_m: {$ref: "#/$defs/nonneg_number", default: 0.01}
          rolling_friction: {$ref: "#/$defs/nonneg_number", default: 0.0}
          margin_m: {$ref: "#/$defs/nonneg_number", default: 0.0}
          impratio: {type: number, minimum: 1, default: 10.0, description: frictional-to-normal impedance ratio of the elliptic cones (1 is MuJoCo's own default; 10 grips more firmly)}
          noslip_iterations: {type: integer, minimum: 0, default: 0}
          cone: {enum: [elliptic, pyramidal], default: elliptic, description: the friction cone (MuJoCo's option.cone)}
      rollout:
        type: object
        additionalProperties: false
        default: {}
        description: the rollout core (dexdata.physics.RolloutParams); control_hz comes from the trajectories
        properties:
          friction: {$ref: "#/$defs/nonneg_number", default: 1.0}
          stop_when_decided: {type: boolean, default: true}
          object_mass_kg: {$ref: "#/$defs/pos_number", default: 0.1}
          finger_stiffness: {$ref: "#/$defs/pos_number", default: 5.0}
          finger_damping: {$ref: "#/$defs/nonneg_number", default: 0.1}
          finger_force_limit: {$ref: "#/$defs/pos_number", default: 50.0}
          root_stiffness_n_per_m: {$ref: "#/$defs/pos_number", default: 10000.0}
          root_damping_n_s_per_m: {$ref: "#/$defs/nonneg_number", default: 200.0}
          root_force_limit_n: {$ref: "#/$defs/pos_number", default: 1000.0}
          root_rot_stiffness_nm_per_rad: {$ref: "#/$defs/pos_number", default: 1000.0}
          root_rot_damping_nm_s_per_rad: {$ref: "#/$defs/nonneg_number", default: 20.0}
          root_rot_force_limit_nm: {$ref: "#/$defs/pos_number", default: 100.0}
          hand_self_collision: {type: boolean, default: false}
          touch_distance_m: {$ref: "#/$defs/nonneg_number", default: 0.0005}
          start_penetration_tol_m: {$ref: "#/$defs/nonneg_number", default: 0.002}
          max_object_speed_m_s: {$ref: "#/$defs/pos_number", default: 10.0}
      lift:
        type: object
        additionalProperties: false
        default: {}
        description: the lift verdict (dexdata.physics.LiftParams)
        properties:
          hold_time_s: {$ref: "#/$defs/nonneg_number", default: 0.5}
          lift_height_m: {$ref: "#/$defs/pos_number", default: 0.4}
          lift_tolerance_m: {$ref: "#/$defs/nonneg_number", default: 0.05}
          min_contact_fingers: {type: integer, minimum: 0, default: 2}
          count_fingers_by: {enum: [link, chain], default: link}
  articulation:
    type: object
    additionalProperties: false
    default: {}
    description: the articulation task (dexdata.grasp.articulation, dexdata.motion.articulation)
    properties:
      objects:
        type: object
        additionalProperties: false
        default: {}
        properties:
          count: {type: integer, minimum: 0, default: 5}
          partnet:
            type: array
            default: []
            description: PartNet-Mobility style folders (mobility.urdf + meshes), ingested as art-pn_<folder>-NNNN
            items:
              type: object
              additionalProperties: false
              required: [path]
              properties:
                path: {type: string, minLength: 1}
                joint: {type: string, minLength: 1}
                target_extent_m: {$ref: "#/$defs/pos_number"}
          families:
            default: all
            oneOf:
              - {const: all}
              - type: array
                minItems: 1
                items: {enum: [laptop, lid_box, drawer, door_cabinet, faucet]}
      grasps_per_object: {type: integer, minimum: 1, default: 16}
      steps: {type: integer, minimum: 0, default: 300}
      num_targets: {type: integer, minimum: 1, default: 32}
      torque_scale_m: {$ref: "#/$defs/pos_number", default: 0.1}
      max_dist_m: {$ref: "#/$defs/pos_number", default: 1.0}
      weights:
        type: object
        additionalProperties: false
        default: {}
        properties:
          fc: {$ref: "#/$defs/nonneg_number", default: 1.0}
          dis: {$ref: "#/$defs/nonneg_number", default: 100.0}
          sdf: {$ref: "#/$defs/nonneg_number", default: 100.0}
          self: {$ref: "#/$defs/nonneg_number", default: 10.0}
          joint: {$ref: "#/$defs/nonneg_number", default: 1.0}
      annealing:
        type: object
        additionalProperties: false
        default: {}
        properties:
          step_size: {$ref: "#/$defs/pos_number", default: 0.005}
          stepsize_period: {type: integer, minimum: 1, default: 50}
          step_decay: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.95}
          mu: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.98}
          starting_temperature: {$ref: "#/$defs/pos_number", default: 18.0}
          temperature_decay: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.95}
          annealing_period: {type: integer, minimum: 1, default: 30}
          switch_possibility: {type: number, minimum: 0, maximum: 1, default: 0.5}
      init:
        type: object
        additionalProperties: false
        default: {}
        properties:
          distance_lower_m: {$ref: "#/$defs/nonneg_number", default: 0.03}
          distance_upper_m: {$ref: "#/$defs/nonneg_number", default: 0.06}
          theta_upper: {type: number, minimum: 0, default: 0.5235987755982988}
          closed_fraction: {type: number, minimum: 0, maximum: 1, default: 0.1}
          jitter_strength: {$ref: "#/$defs/nonneg_number", default: 0.1}
          num_contacts: {type: integer, minimum: 1, default: 4}
      keep:
        type: object
        additionalProperties: false
        default: {}
        properties:
          max_e_tws: {$ref: "#/$defs/nonneg_number"}
          max_e_dis: {$ref: "#/$defs/nonneg_number"}
          max_e_sdf: {$ref: "#/$defs/nonneg_number"}
          max_e_self: {$ref: "#/$defs/nonneg_number"}
          max_e_joint: {$ref: "#/$defs/nonneg_number"}
          max_energy: {$ref: "#/$defs/nonneg_number"}
      opening:
        type: object
        additionalProperties: false
        default: {}
        properties:
          open_rad: {$ref: "#/$defs/pos_number", default: 0.5}
          open_margin_rad: {$ref: "#/$defs/nonneg_number", default: 0.1}
          open_m: {$ref: "#/$defs/pos_number", default: 0.1}
          open_margin_m: {$ref: "#/$defs/nonneg_number", default: 0.02}
  generate:
    type: object
    additionalProperties: false
    default: {}
    description: the iterative data engine (dexdata.generate, dexdata.model, dexdata.debias)
    properties:
      rounds: {type: integer, minimum: 0, default: 2}
      scaling_ratio: {$ref: "#/$defs/pos_number", default: 10}
      max_proposals: {type: [integer, "null"], minimum: 1, default: null}
      shard_size:
        type: [integer, "null"]
        minimum: 1
        default: null
        description: objects per shard of a round's planning and simulation jobs; null = all objects (one job per hand and round)
      model:
        type: object
        additionalProperties: false
        default: {}
        properties:
          pointnet_layers:
            type: array
            items: {$ref: "#/$defs/pos_int"}
            minItems: 5
            maxItems: 5
            default: [3, 64, 128, 1024, 256]
          cvae_layers:
            type: array
            items: {$ref: "#/$defs/pos_int"}
            minItems: 1
            default: [256, 512, 256]
          latent_dim: {$ref: "#/$defs/pos_int", default: 256}
          conditions:
            type: array
            items: {enum: [rotation, translation, joints, point]}
            uniqueItems: true
            default: [point]
          global_points: {$ref: "#/$defs/pos_int", default: 1024}
          pos_scale_m: {$ref: "#/$defs/pos_number", default: 0.05}
      train:
        type: object
        additionalProperties: false
        default: {}
        properties:
          steps: {type: integer, minimum: 1, default: 300}
          batch_size: {$ref: "#/$defs/pos_int", default: 32}
          lr: {$ref: "#/$defs/pos_number", default: 0.001}
          contact_threshold_m: {$ref: "#/$defs/pos_number", default: 0.005}
          log_every: {type: integer, minimum: 0, default: 50}
          weights:
            type: object
            additionalProperties: false
            default: {}
            properties:
              recon: {$ref: "#/$defs/nonneg_number", default: 1.0}
              kl: {$ref: "#/$defs/nonneg_number", default: 0.0001}
              sdf: {$ref: "#/$defs/nonneg_number", default: 0.0001}
              dis: {$ref: "#/$defs/nonneg_number", default: 0.0001}
              smooth: {$ref: "#/$defs/nonneg_number", default: 0.00001}
      post_opt:
        type: object
        additionalProperties: false
        default: {}
        properties:
          steps: {type: integer, minimum: 0, default: 100}
          batch_size: {$ref: "#/$defs/pos_int", default: 1024}
          num_contacts: {$ref: "#/$defs/pos_int", default: 4}
          weights:
            type: object
            additionalProperties: false
            default: {}
            properties:
              dis: {$ref: "#/$defs/nonneg_number", default: 100.0}
              sdf: {$ref: "#/$defs/nonneg_number", default: 100.0}
              self: {$ref: "#/$defs/nonneg_number", default: 10.0}
              joint: {$ref: "#/$defs/nonneg_number", default: 1.0}
          annealing:
            type: object
            additionalProperties: false
            default: {}
            properties:
              step_size: {$ref: "#/$defs/pos_number", default: 0.001}
              stepsize_period: {$ref: "#/$defs/pos_int", default: 50}
              step_decay: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.95}
              mu: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.98}
              starting_temperature: {$ref: "#/$defs/pos_number", default: 0.1}
              temperature_decay: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.95}
              annealing_period: {$ref: "#/$defs/pos_int", default: 30}
              switch_possibility: {type: number, minimum: 0, maximum: 1, default: 0.0}
      keep:
        type: object
        additionalProperties: {$ref: "#/$defs/nonneg_number"}
        propertyNames: {enum: [max_e_dis, max_e_sdf, max_e_self, max_e_joint, max_energy]}
        default: {max_e_dis: 0.04, max_e_sdf: 0.005, max_e_self: 0.005, max_e_joint: 0.001}
      rebalance:
        type: object
        additionalProperties: false
        default: {}
        properties:
          max_per_item: {type: [integer, "null"], minimum: 1, default: 64}
      articulation:
        type: object
        additionalProperties: false
        default: {}
        description: the articulation rounds (docs/generate.md, Articulation rounds), beside the lift's
        properties:
          max_proposals:
            type: [integer, "null"]
            minimum: 1
            default: 32
            description: articulation proposals per hand and round at most (null means no cap)
          min_proposals:
            type: integer
            minimum: 0
            default: 32
            description: articulation proposals per hand and round at least, for a hand whose round r-1 is not empty (at most max_proposals)
          num_points:
            type: integer
            minimum: 2
            multipleOf: 2
            default: 512
            description: points of an articulated object's cloud, half on the moving part
          handle_radius_m:
            $ref: "#/$defs/pos_number"
            default: 0.06
            description: condition points are the moving part's points this close to the handle point
          max_per_object:
            type: [integer, "null"]
            minimum: 1
            default: 64
            description: demonstrations per articulated object at most (new rows only are dropped)
          train:
            type: object
            default: {}
            description: generate.train keys that differ for the articulation model (merged over it)
          post_opt:
            type: object
            default: {steps: 300, annealing: {stepsize_period: 3, annealing_period: 2}}
            description: generate.post_opt keys that differ for the articulation E_post (whole values replace the lift's)
      debias:
        type: object
        additionalProperties: false
        default: {}
        properties:
          point_smoothing: {$ref: "#/$defs/pos_number", default: 1.0}
          object_smoothing: {$ref: "#/$defs/pos_number", default: 1.0}
          min_proposals_per_object: {type: integer, minimum: 0, default: 1}
          min_point_height_m: {$ref: "#/$defs/nonneg_number", default: 0.02}
          near_side_band_m: {type: [number, "null"], minimum: 0, default: null}
  evaluate:
    type: object
    additionalProperties: false
    default: {}
    description: single-frame grasp synthesis on the test split (dexdata.evaluate)
    properties:
      hands: {type: array, items: {type: string}, uniqueItems: true, default: [shadow]}
      train_on: {enum: [kept, success], default: kept}
      steps: {type: integer, minimum: 1, default: 300}
      samples_per_item: {type: integer, minimum: 1, default: 64}
      ablations:
        type: array
        items: {enum: [no_sdf, no_dis]}
        uniqueItems: true
        default: [no_sdf, no_dis]
      train_sizes:
        type: [array, "null"]
        items: {$ref: "#/$defs/pos_int"}
        minItems: 1
        description: the learning curve, every variant trained on nested random subsets of the train poses of these sizes (strictly increasing); null or absent = one model per variant on every pose
      epochs:
        type: [number, "null"]
        exclusiveMinimum: 0
        description: null or absent = every model trains `steps` steps; else at least this many passes over its training poses, steps = max(steps, ceil(epochs x poses / generate.train.batch_size)), so that a learning curve's larger sets are not under-fitted
  benchmark:
    type: object
    additionalProperties: false
    default: {}
    description: policies trained on a release and evaluated closed-loop in dexdata.envs (dexdata.policy, target benchmark, docs/benchmark.md)
    properties:
      release:
        type: [string, "null"]
        default: null
        description: the release folder to train and evaluate on; null = the release this config builds (release.root/name/version)
      tasks:
        type: array
        items: {enum: [lift, articulation]}
        uniqueItems: true
        minItems: 1
        default: [lift, articulation]
      hands:
        type: [array, "null"]
        items: {type: string}
        uniqueItems: true
        default: null
        description: hands to benchmark; null = hands.build (each must have demonstrations of every task in the release)
      policies:
        type: array
        items: {enum: [bc_pointnet, dexsimple]}
        uniqueItems: true
        minItems: 1
        default: [bc_pointnet, dexsimple]
      splits:
        type: array
        items: {enum: [train, test_seen, test_unseen]}
        uniqueItems: true
        minItems: 1
        default: [train, test_seen, test_unseen]
      episodes: {$ref: "#/$defs/pos_int", default: 20, description: closed-loop episodes per split (fixed seeds)}
      backend:
        enum: [sapien, mujoco, mjwarp]
        default: sapien
        description: physics of the closed-loop evaluation; sapien = the dexdata.envs environments (the reference, one episode at a time); mujoco = MuJoCo C and mjwarp = MuJoCo Warp, a split's episodes as one batch (docs/benchmark.md)
      split_seed: {type: integer, minimum: 0, default: 0, description: the envs' held-out draw of test_seen (training replays and evaluation use the same)}
      temporal_decay: {$ref: "#/$defs/nonneg_number", default: 0.01, description: ACT's temporal ensembling weight exp(-m i) (m; 0 = plain mean)}
      network:
        type: object
        additionalProperties: false
        default: {}
        properties:
          horizon: {$ref: "#/$defs/pos_int", default: 50, description: actions per predicted chunk (the paper's n)}
          num_points: {$ref: "#/$defs/pos_int", default: 512, description: points of the single-view object cloud}
          global_points: {$ref: "#/$defs/pos_int", default: 256, description: leading cloud points the PointNet pools over (CPU cost)}
          pointnet_layers: {type: array, items: {$ref: "#/$defs/pos_int"}, minItems: 5, maxItems: 5, default: [3, 64, 128, 1024, 256]}
          hidden_layers: {type: array, items: {$ref: "#/$defs/pos_int"}, minItems: 1, default: [256, 512, 256]}
          latent_dim: {$ref: "#/$defs/pos_int", default: 256, description: DexSimple latent size}
      train:
        type: object
        additionalProperties: false
        default: {}
        properties:
          steps: {$ref: "#/$defs/pos_int", default: 2000}
          batch_size: {$ref: "#/$defs/pos_int", default: 64}
          lr: {$ref: "#/$defs/pos_number", default: 0.0001}
          weight_decay: {$ref: "#/$defs/nonneg_number", default: 0.0001}
          log_every: {type: integer, minimum: 0, default: 100}
          threads: {$ref: "#/$defs/pos_int", default: 2, description: torch CPU threads of each training job (the rule's threads; ci.yaml 1 so two trainings run at once on 2 cores)}
      scaling:
        type: object
        additionalProperties: false
        default: {}
        description: the data-scaling curve (the same training on shares of the training demonstrations)
        properties:
          policies:
            type: array
            items: {enum: [bc_pointnet, dexsimple]}
            uniqueItems: true
            default: [dexsimple]
          fractions:
            type: array
            items: {type: number, exclusiveMinimum: 0, maximum: 1}
            uniqueItems: true
            default: [0.01, 0.1, 1.0]
  resources:
    type: object
    additionalProperties: false
    default: {}
    description: what the heavy jobs declare to a scheduler (runtime, mem_mb), from their measured cost (dexdata.resources)
    properties:
      safety_factor:
        $ref: "#/$defs/pos_number"
        default: 3.0
        description: declared = measured cost model x this x the attempt number
      min_runtime_min: {$ref: "#/$defs/pos_int", default: 10, description: the smallest declared runtime (minutes)}
      min_mem_mb: {$ref: "#/$defs/pos_int", default: 1000, description: the smallest declared memory (MB)}
  release:
    type: object
    additionalProperties: false
    default: {}
    description: the versioned release (dexdata.release)
    properties:
      name: {type: string, pattern: "^[A-Za-z0-9_.-]+$", default: dexdata-default}
      version: {type: string, pattern: "^[0-9]+\\.[0-9]+\\.[0-9]+([-+][0-9A-Za-z.-]+)?$", default: 0.1.0}
      root: {type: string, minLength: 1, default: data/releases}
      rows_per_group: {$ref: "#/$defs/pos_int", default: 4096}
      rows_per_file: {$ref: "#/$defs/pos_int", default: 100000}
      date_published:
        type: [string, "null"]
        pattern: "^[0-9]{4}-[0-9]{2}-[0-9]{2}$"
        default: null
        description: croissant.json datePublished (YYYY-MM-DD); null = the date of the git commit
      url:
        type: [string, "null"]
        default: null
        description: where the release is published (croissant.json url, dataset card)
  hands:
    type: object
    additionalProperties: false
    required: [build, registry]
    properties:
      build: {type: array, items: {type: string}, uniqueItems: true}
      on_invalid:
        enum: [stop, skip]
        default: stop
        description: >-
          a hand of build whose description is invalid (checked before any job): stop the run, or
          skip the hand and record it in assets/hand_rejects.parquet (docs/hands.md)
      spheres:
        type: object
        additionalProperties: false
        default: {}
        properties:
          per_link: {type: integer, minimum: 1, default: 10}
          max_per_link: {type: integer, minimum: 1, default: 24}
          tolerance_m: {$ref: "#/$defs/pos_number", default: 0.003}
          coverage_target: {type: number, minimum: 0, maximum: 1, default: 0.95}
          surface_samples: {type: integer, minimum: 64, default: 4096}
      contacts:
        type: object
        additionalProperties: false
        default: {}
        properties:
          per_link: {type: integer, minimum: 1, default: 16}
          palm: {type: integer, minimum: 0, default: 32}
          min_cos: {type: number, minimum: -1, maximum: 1, default: 0.5}
      registry:
        type: object
        propertyNames: {$ref: "#/$defs/name"}
        additionalProperties: {$ref: "#/$defs/hand_entry"}
