<!-- A glass sphere (dielectric, bk7) on a checkerboard floor: refraction
     flips and shrinks the floor, Fresnel reflects the light and the sky, and
     the path tracer carries light through the glass into a focused caustic.
     gonio render examples/glass_sphere.xml -o glass.png -->
<scene version="3.0.0">
    <default name="spp" value="128"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>

    <integrator type="path"><integer name="max_depth" value="12"/></integrator>

    <sensor type="perspective">
        <float name="fov" value="35"/>
        <transform name="to_world"><lookat origin="0, -6, 2.2" target="0, 0, 0.8" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/><integer name="height" value="$height"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>

    <texture type="checkerboard" id="checks">
        <rgb name="color0" value="0.8, 0.8, 0.75"/>
        <rgb name="color1" value="0.15, 0.2, 0.35"/>
        <transform name="to_uv"><scale x="10" y="10"/></transform>
    </texture>

    <shape type="rectangle">
        <transform name="to_world"><scale x="6" y="6"/></transform>
        <bsdf type="diffuse"><ref name="reflectance" id="checks"/></bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="0" y="0" z="0.8"/>
        <float name="radius" value="0.8"/>
        <bsdf type="dielectric"><string name="int_ior" value="bk7"/></bsdf>
    </shape>

    <!-- A small bright square lamp up and to the left, and a dim blue sky. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="1.2" y="1.2"/>
            <rotate x="1" angle="180"/>
            <translate x="-2" y="1" z="4"/>
        </transform>
        <emitter type="area"><rgb name="radiance" value="12, 11, 10"/></emitter>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.15, 0.2, 0.3"/></emitter>
</scene>
