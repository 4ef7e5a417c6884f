<!-- A roughness series: five metal spheres, GGX α = 0.01 … 0.5, mirror a
     bright window and a checkerboard; the reflection blurs as α grows.
     Needs the glossy models (roughconductor). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="640"/>
    <default name="height" value="200"/>

    <integrator type="path"><integer name="max_depth" value="6"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, -13, 2.2" target="0, 0, 0.5" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$width"/><integer name="height" value="$height"/></film>
    </sensor>
    <texture type="checkerboard" id="checks">
        <rgb name="color0" value="0.7"/><rgb name="color1" value="0.1"/>
        <transform name="to_uv"><scale x="32" y="32"/></transform>
    </texture>
    <shape type="rectangle">
        <transform name="to_world"><scale x="20" y="20"/></transform>
        <bsdf type="diffuse"><ref name="reflectance" id="checks"/></bsdf>
    </shape>
    <shape type="rectangle">
        <!-- A wide window behind the camera, facing the spheres. -->
        <transform name="to_world"><scale x="5" y="1.5"/><rotate x="1" angle="-90"/><translate y="-16" z="3"/></transform>
        <emitter type="area"><rgb name="radiance" value="6"/></emitter>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.1"/></emitter>
    <shape type="sphere"><point name="center" x="-4" y="0" z="0.7"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.01"/><string name="material" value="Ag"/></bsdf></shape>
    <shape type="sphere"><point name="center" x="-2" y="0" z="0.7"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.05"/><string name="material" value="Ag"/></bsdf></shape>
    <shape type="sphere"><point name="center" x="0" y="0" z="0.7"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.1"/><string name="material" value="Ag"/></bsdf></shape>
    <shape type="sphere"><point name="center" x="2" y="0" z="0.7"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.25"/><string name="material" value="Ag"/></bsdf></shape>
    <shape type="sphere"><point name="center" x="4" y="0" z="0.7"/><float name="radius" value="0.7"/>
        <bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.5"/><string name="material" value="Ag"/></bsdf></shape>
</scene>
