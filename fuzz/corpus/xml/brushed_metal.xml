<!-- Anisotropic brushed metal: GGX with α_u = 0.02 along the brushing
     direction and α_v = 0.35 across it. The shading frame's U axis is dp/du:
     on the sphere it runs along the parallels (φ), so the highlights of the
     two lamps stretch into arcs along the meridians; the plate is brushed
     along x. Needs the glossy models (roughconductor). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>

    <integrator type="path"><integer name="max_depth" value="6"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="38"/>
        <transform name="to_world"><lookat origin="0, -6, 3" target="0, 0, 0.6" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$width"/><integer name="height" value="$height"/></film>
    </sensor>
    <bsdf type="roughconductor" id="brushed">
        <string name="distribution" value="ggx"/>
        <float name="alpha_u" value="0.02"/>
        <float name="alpha_v" value="0.35"/>
        <string name="material" value="Al"/>
    </bsdf>
    <shape type="sphere"><point name="center" x="0.9" y="0" z="0.8"/><float name="radius" value="0.8"/><ref id="brushed"/></shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="1.2" y="1.2"/><translate x="-1.3" z="0.01"/></transform>
        <ref id="brushed"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="8" y="8"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2"/></bsdf>
    </shape>
    <shape type="sphere"><point name="center" x="-2" y="2" z="4"/><float name="radius" value="0.3"/>
        <emitter type="area"><rgb name="radiance" value="80"/></emitter></shape>
    <shape type="sphere"><point name="center" x="3" y="1" z="3"/><float name="radius" value="0.3"/>
        <emitter type="area"><rgb name="radiance" value="40, 50, 80"/></emitter></shape>
    <emitter type="constant"><rgb name="radiance" value="0.05"/></emitter>
</scene>
